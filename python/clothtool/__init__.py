"""clothtool: cloth-manipulation recordings, dGLI cloth coordinates and simulation.

The work happens in Rust (``clothtool._clothtool``); this package re-exports it. Arrays
cross as numpy arrays whose dtype and shape each docstring states.

>>> import clothtool
>>> rec = clothtool.read("clothtool-demo/corner_fold.xml")        # doctest: +SKIP
>>> rec.positions.shape, rec.positions.dtype                      # doctest: +SKIP
((121, 400, 3), dtype('float32'))
>>> clothtool.dgli(rec.positions, grid=rec.grid).shape            # doctest: +SKIP
(121, 28)

Scale-out over a Dask cluster lives in :mod:`clothtool.dask`.
"""

from clothtool import _clothtool as _native
from clothtool._clothtool import *  # noqa: F401,F403

__version__: str = _native.version()
__all__ = sorted(
    getattr(_native, "__all__", [n for n in dir(_native) if not n.startswith("_")])
)
