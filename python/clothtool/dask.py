"""Scale clothtool out over a Dask cluster: one file (or one episode) per task.

Each task runs the Rust code of one file on a worker; the results are concatenated in input
order, so :func:`extract_dgli` returns exactly what :func:`clothtool.extract_dgli` returns on
one machine (the rows do not depend on where or in which order tasks ran).

Threads: clothtool's Rust code uses a rayon thread pool inside each task. A Dask worker that
already runs several tasks at once should give each task few threads, or rayon and Dask
oversubscribe the cores. Every task here sets ``RAYON_NUM_THREADS`` (before the worker's
first rayon call) and passes ``threads=`` explicitly; choose ``rayon_threads`` so that
``threads_per_worker * rayon_threads`` is about the cores per worker process. To set the
variable for every worker process from the start, pass :func:`worker_env` to the cluster
(``LocalCluster(..., env=worker_env(1))``, or ``dask worker --nthreads 4`` with
``RAYON_NUM_THREADS=1`` in the worker's environment).

Running on a real cluster
-------------------------
1. Install the same clothtool on the scheduler, every worker and the client machine
   (``pip install .`` from the repository, or the wheel it builds: the wheel is abi3, so one
   file serves every CPython >= 3.9 on that platform). Versions must match: the workers
   import ``clothtool`` to run tasks.
2. Start the scheduler and workers, e.g.::

       dask scheduler                                   # on the head node, port 8786
       RAYON_NUM_THREADS=1 dask worker tcp://HEAD:8786 --nworkers 8 --nthreads 1

   (or use dask-jobqueue / dask-kubernetes; keep ``RAYON_NUM_THREADS`` times ``--nthreads``
   at the cores per worker process).
3. Put the recordings on storage every worker can read under the same path (NFS, a
   shared volume); tasks receive paths, not file contents.
4. From the client::

       from distributed import Client
       import clothtool.dask
       client = Client("tcp://HEAD:8786")
       table = clothtool.dask.extract_dgli(["/shared/recordings"], client=client)
       table["features"].shape   # (rows, 28)

Directories are expanded on the client (:func:`clothtool.collect_recordings`), so every
worker gets one file.
"""

from __future__ import annotations

import os
from typing import Any, Dict, List, Optional, Sequence, Union

import numpy as np

import clothtool

PathLike = Union[str, "os.PathLike[str]"]

__all__ = [
    "extract_dgli",
    "extract_dgli_bag",
    "generate",
    "generate_bag",
    "simulate_bag",
    "worker_env",
]


def worker_env(rayon_threads: int = 1) -> Dict[str, str]:
    """Environment for worker processes: ``{"RAYON_NUM_THREADS": str(rayon_threads)}``.

    Pass it as ``env=`` to ``distributed.LocalCluster`` / ``Nanny``.
    """
    return {"RAYON_NUM_THREADS": str(int(rayon_threads))}


def _set_threads(rayon_threads: int) -> None:
    # Takes effect if rayon's global pool has not started in this process yet; the
    # explicit `threads=` below bounds the pool either way.
    os.environ.setdefault("RAYON_NUM_THREADS", str(rayon_threads))


def _extract_one(path: str, rayon_threads: int, options: Dict[str, Any]) -> Dict[str, Any]:
    """One task: the feature table of one file (failures listed, never raised here)."""
    _set_threads(rayon_threads)
    return clothtool.extract_dgli([path], threads=rayon_threads, errors="skip", **options)


def extract_dgli_bag(
    paths: Union[PathLike, Sequence[PathLike]],
    *,
    rayon_threads: int = 1,
    **options: Any,
):
    """A ``dask.bag.Bag`` with one partition per recording, each item the
    :func:`clothtool.extract_dgli` dict of that one file. ``options`` are
    ``extract_dgli``'s keyword arguments (``repr``, ``method``, ``offset``, ``eps``,
    ``image_size``; ``all_formats`` applies to the directory expansion)."""
    import dask.bag as db

    files = clothtool.collect_recordings(
        [paths] if isinstance(paths, (str, os.PathLike)) else list(paths),
        all_formats=options.pop("all_formats", False),
    )
    bag = db.from_sequence(files, npartitions=max(1, len(files)))
    return bag.map(_extract_one, rayon_threads, options)


def _concatenate(parts: List[Dict[str, Any]], raise_failures: bool) -> Dict[str, Any]:
    """Joins per-file tables in input order, renumbering the recording index."""
    failures = [f for p in parts for f in p["failures"]]
    if raise_failures and failures:
        lines = "\n".join(msg for _, msg in failures)
        raise clothtool.FeatureError(
            f"{len(failures)} of {len(parts)} files failed:\n{lines}"
        )
    width = next((p["features"].shape[1] for p in parts if len(p["frame"])), 0)
    if any(len(p["frame"]) and p["features"].shape[1] != width for p in parts):
        raise clothtool.FeatureError("files have different feature widths")
    out: Dict[str, Any] = {
        "recording": np.concatenate(
            [np.full(len(p["frame"]), k, dtype=np.uint32) for k, p in enumerate(parts)]
            or [np.zeros(0, np.uint32)]
        ),
        "frame": np.concatenate([p["frame"] for p in parts] or [np.zeros(0, np.uint32)]),
        "time": np.concatenate([p["time"] for p in parts] or [np.zeros(0)]),
        "grasp_state": np.concatenate(
            [p["grasp_state"] for p in parts] or [np.zeros(0, np.int8)]
        ),
        "features": np.concatenate(
            [p["features"].reshape(-1, width) for p in parts] or [np.zeros((0, width))]
        ),
        "columns": next((p["columns"] for p in parts if p["columns"]), []),
        "files": [f for p in parts for f in p["files"]],
        "failures": failures,
    }
    return out


def extract_dgli(
    paths: Union[PathLike, Sequence[PathLike]],
    *,
    client: Any = None,
    rayon_threads: int = 1,
    errors: str = "raise",
    **options: Any,
) -> Dict[str, Any]:
    """:func:`clothtool.extract_dgli` over a Dask cluster, one file per task.

    ``client``: a ``distributed.Client`` (default: the current one if any, else Dask's
    default scheduler). Returns the same dict as ``clothtool.extract_dgli`` on the same
    paths: rows in input order, ``recording`` indexing ``files``.
    """
    if errors not in ("raise", "skip"):
        raise ValueError(f'errors must be "raise" or "skip", got {errors!r}')
    bag = extract_dgli_bag(paths, rayon_threads=rayon_threads, **options)
    parts = client.compute(bag).result() if client is not None else bag.compute()
    return _concatenate(list(parts), errors == "raise")


def _simulate_one(job: Dict[str, Any], rayon_threads: int, out_dir: str) -> Dict[str, Any]:
    _set_threads(rayon_threads)
    job = dict(job)
    path = os.path.join(out_dir, job.pop("name"))
    rec = clothtool.simulate(**job)
    clothtool.write(path, rec)
    return {"path": path, "frames": len(rec)}


def simulate_bag(
    jobs: Sequence[Dict[str, Any]],
    out_dir: PathLike,
    *,
    rayon_threads: int = 1,
):
    """Demonstration generation over Dask: a bag with one task per episode.

    Each job is a dict of :func:`clothtool.simulate` keyword arguments (``trace`` a
    built-in name or a trace file path every worker can read: tasks travel as plain data)
    plus ``"name"``, the output file name (``"ep_0007.xml"`` or ``.mcap``). Each task
    simulates its episode and writes it atomically into ``out_dir`` (storage every worker
    can reach); the bag's items are ``{"path", "frames"}``, in job order.
    """
    import dask.bag as db

    for job in jobs:
        if "name" not in job:
            raise ValueError("every simulate job needs a 'name' (its output file name)")
    bag = db.from_sequence(list(jobs), npartitions=max(1, len(jobs)))
    return bag.map(_simulate_one, rayon_threads, os.fspath(out_dir))


def _generate_one(
    index: int, out: str, rayon_threads: int, options: Dict[str, Any]
) -> Dict[str, Any]:
    """One task: demonstration ``index`` of the plan, written into ``out``."""
    _set_threads(rayon_threads)
    return clothtool.generate_one(out, index, threads=rayon_threads, **options)


def generate_bag(out: PathLike, *, rayon_threads: int = 1, **options: Any):
    """A ``dask.bag.Bag`` with one task per demonstration of
    ``clothtool.generate_plan(out, **options)``: each task makes and writes one recording
    into ``out`` (:func:`clothtool.generate_one`) and its item is the demonstration's
    row, in plan order. The manifest is not written: pass the computed rows to
    :func:`clothtool.write_generate_manifest` (:func:`generate` does both).

    The options are checked on the client first (the plan is made there), so a bad
    option raises here, not in a worker.
    """
    import dask.bag as db

    out = os.fspath(out)
    plan = clothtool.generate_plan(out, **options)
    bag = db.from_sequence(range(len(plan)), npartitions=max(1, len(plan)))
    return bag.map(_generate_one, out, rayon_threads, options)


def generate(
    out: PathLike,
    *,
    reps: int = 3,
    extra: int = 66,
    seed: int = 0,
    format: str = "xml",
    randomize_pose: bool = False,
    count: int = 81,
    scene: str = "napkin",
    rate: float = 10.0,
    labels: Optional[PathLike] = None,
    grasp_types: Optional[PathLike] = None,
    graph: Optional[PathLike] = None,
    client: Any = None,
    rayon_threads: int = 1,
) -> List[Dict[str, Any]]:
    """:func:`clothtool.generate` over a Dask cluster, one demonstration per task.

    Writes the same files into ``out`` as ``clothtool.generate`` (and ``clothtool
    generate``) with the same options: every recording, named and byte for byte the
    same, from the task that made it, then ``manifest.csv`` once, from the client, after
    every task finished. ``out`` (and the scene and registry files, if given) must be on
    storage every worker reaches under the same path. Files already in ``out`` are kept
    (resume). Returns the rows ``clothtool.generate`` returns, in plan order;
    ``clothtool.generate_summary(rows)`` is the CLI's summary.

    ``client``: a ``distributed.Client``, a scheduler address (``"tcp://host:8786"``,
    connected for this call only), or None for Dask's default (the current client if
    there is one, else the local scheduler). ``rayon_threads``: threads per task (see the
    module docs).
    """
    options: Dict[str, Any] = dict(
        reps=reps,
        extra=extra,
        seed=seed,
        format=format,
        randomize_pose=randomize_pose,
        count=count,
        scene=scene,
        rate=rate,
        labels=labels,
        grasp_types=grasp_types,
        graph=graph,
    )
    if isinstance(rayon_threads, bool) or not isinstance(rayon_threads, int) or rayon_threads < 1:
        raise ValueError(f"rayon_threads must be a positive integer, got {rayon_threads!r}")
    bag = generate_bag(out, rayon_threads=rayon_threads, **options)
    if isinstance(client, str):
        from distributed import Client

        with Client(client) as connected:
            rows = connected.compute(bag).result()
    elif client is not None:
        rows = client.compute(bag).result()
    else:
        rows = bag.compute()
    rows = list(rows)
    clothtool.write_generate_manifest(out, rows, **options)
    return rows
