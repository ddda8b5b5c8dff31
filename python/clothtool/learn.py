"""Cloth-state classifiers with scikit-learn, on clothtool's features and ground-truth labels.

The features come from :func:`clothtool.extract_dgli` and the labels from
:func:`clothtool.label_frames` (the Rust code behind ``clothtool extract-dgli`` and
``clothtool label``); this module joins them by (recording, frame) and hands plain numpy
arrays to scikit-learn, which no Rust crate knows about.

>>> from clothtool import learn                                         # doctest: +SKIP
>>> X, y, groups = learn.dataset(["demos/"], repr="dgli")               # doctest: +SKIP
>>> model = learn.fit(X, y)                                             # doctest: +SKIP
>>> learn.label_all(["demos/", "randomised/"], model)                   # doctest: +SKIP

Needs scikit-learn (``pip install clothtool[learn]``).
"""

from __future__ import annotations

import csv
import importlib
import io
import os
import tempfile
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from clothtool import _clothtool as _native

__all__ = [
    "REPRESENTATIONS",
    "dataset",
    "signature_labels",
    "fit",
    "predict",
    "make_estimator",
    "label_all",
    "labels_path",
]

_Path = Union[str, "os.PathLike[str]"]

#: Representation names of this module -> the names ``extract_dgli`` takes.
REPRESENTATIONS: Dict[str, str] = {
    "dgli": "dgli",
    "border": "normalized_border",
    "image": "image",
}

#: The estimator :func:`fit` uses when given none (the paper's classifier).
DEFAULT_ESTIMATOR = "sklearn.ensemble.RandomForestClassifier"


def _paths(dirs: Union[_Path, Sequence[_Path]]) -> List[str]:
    if isinstance(dirs, (str, os.PathLike)):
        return [os.fspath(dirs)]
    return [os.fspath(d) for d in dirs]


def _repr(repr: str) -> str:
    try:
        return REPRESENTATIONS[repr]
    except KeyError:
        raise ValueError(
            f"repr must be one of {', '.join(REPRESENTATIONS)}, got {repr!r}"
        ) from None


def _keys(recording: np.ndarray, frame: np.ndarray) -> np.ndarray:
    return (recording.astype(np.uint64) << np.uint64(32)) | frame.astype(np.uint64)


def dataset(
    dirs: Union[_Path, Sequence[_Path]],
    repr: str = "dgli",
    *,
    image_size: int = 64,
    min_grasp: Optional[float] = None,
    min_travel: Optional[float] = None,
    still: Optional[float] = None,
    flat_frames: Optional[int] = None,
    labels: Optional[_Path] = None,
    grasp_types: Optional[_Path] = None,
    graph: Optional[_Path] = None,
    info: Optional[Dict[str, Any]] = None,
) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The labelled frames of the recordings in ``dirs`` as ``X, y, groups``.

    - ``X``: (R, W) float64 features of each labelled frame: ``repr`` "dgli" (28
      coordinates), "border" (the normalised border, 3 per border vertex) or "image"
      (``image_size``² pixels).
    - ``y``: (R,) str, the ground-truth label (``clothtool label``'s rules: corrections
      removed, recordings that do not follow their path left out).
    - ``groups``: (R,) str, the recording each frame comes from, to split by
      demonstration (``sklearn.model_selection.GroupShuffleSplit``).

    The cleaning options and registry files are those of :func:`clothtool.label_frames`.
    If ``info`` is a dict it receives the labelling's "summary", "excluded",
    "label_names" and "files".
    """
    paths = _paths(dirs)
    lab = _native.label_frames(
        paths,
        min_grasp=min_grasp,
        min_travel=min_travel,
        still=still,
        flat_frames=flat_frames,
        labels=labels,
        grasp_types=grasp_types,
        graph=graph,
    )
    feats = _native.extract_dgli(paths, repr=_repr(repr), image_size=image_size)
    if list(lab["files"]) != list(feats["files"]):
        raise _native.ClothtoolError(
            "the labelled and the featurised file lists differ; were files added meanwhile?"
        )
    row_of = {k: i for i, k in enumerate(_keys(feats["recording"], feats["frame"]).tolist())}
    try:
        rows = np.fromiter(
            (row_of[k] for k in _keys(lab["recording"], lab["frame"]).tolist()),
            dtype=np.int64,
            count=len(lab["label"]),
        )
    except KeyError as e:  # a labelled frame the feature table lacks: a broken invariant
        raise _native.ClothtoolError(f"labelled frame {e} has no features") from None
    files = np.asarray(lab["files"], dtype=object)
    X = np.asarray(feats["features"])[rows]
    y = np.asarray(lab["label"], dtype=str)
    groups = files[lab["recording"].astype(np.int64)].astype(str) if len(y) else np.array([], dtype=str)
    if info is not None:
        for k in ("summary", "excluded", "label_names", "files"):
            info[k] = lab[k]
    return X, y, groups


def signature_labels(
    dirs: Union[_Path, Sequence[_Path]],
    *,
    min_grasp: Optional[float] = None,
    min_travel: Optional[float] = None,
    still: Optional[float] = None,
    flat_frames: Optional[int] = None,
    labels: Optional[_Path] = None,
    grasp_types: Optional[_Path] = None,
    graph: Optional[_Path] = None,
) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The labeller that needs no training, on the labelled frames of ``dirs``: returns
    ``y, y_signature, groups``, the ground truth, the label whose registry signature
    (footprint, outline, aspect, layers) is nearest to each frame's measured one, and the
    recording of each frame. The rows are those of :func:`dataset` with the same
    arguments, in the same order."""
    lab = _native.label_frames(
        _paths(dirs),
        min_grasp=min_grasp,
        min_travel=min_travel,
        still=still,
        flat_frames=flat_frames,
        labels=labels,
        grasp_types=grasp_types,
        graph=graph,
        signatures=True,
    )
    files = np.asarray(lab["files"], dtype=object)
    y = np.asarray(lab["label"], dtype=str)
    groups = files[lab["recording"].astype(np.int64)].astype(str) if len(y) else np.array([], dtype=str)
    return y, np.asarray(lab["signature"], dtype=str), groups


def make_estimator(spec: Union[str, Any, None] = None, **params: Any) -> Any:
    """An unfitted scikit-learn estimator: ``spec`` is an estimator (cloned), a dotted
    class path ("sklearn.svm.SVC") or None for the random forest; ``params`` go to the
    constructor (or ``set_params``)."""
    from sklearn.base import clone

    if spec is None:
        spec = DEFAULT_ESTIMATOR
    if isinstance(spec, str):
        module, _, name = spec.rpartition(".")
        if not module:
            raise ValueError(f"classifier {spec!r}: expected a dotted path like {DEFAULT_ESTIMATOR}")
        try:
            cls = getattr(importlib.import_module(module), name)
        except (ImportError, AttributeError) as e:
            raise ValueError(f"classifier {spec!r}: {e}") from None
        return cls(**params)
    est = clone(spec)
    if params:
        est.set_params(**params)
    return est


def fit(X: np.ndarray, y: np.ndarray, estimator: Union[str, Any, None] = None, **params: Any) -> Any:
    """Fits a fresh copy of ``estimator`` (see :func:`make_estimator`; default: a random
    forest) on ``X``, ``y`` and returns it; the given estimator is not modified."""
    model = make_estimator(estimator, **params)
    model.fit(X, y)
    return model


def predict(model: Any, X: np.ndarray) -> np.ndarray:
    """(R,) labels ``model`` predicts for the rows of ``X`` (empty input, empty output)."""
    X = np.asarray(X)
    if len(X) == 0:
        return np.array([], dtype=str)
    return np.asarray(model.predict(X))


def labels_path(recording: _Path, suffix: str = ".labels.csv") -> str:
    """Where :func:`label_all` writes a recording's labels: beside it, its file name plus
    ``suffix`` (``a.mcap`` -> ``a.mcap.labels.csv``, so ``a.xml`` and ``a.mcap`` never
    collide)."""
    return os.fspath(recording) + suffix


def _write_atomically(path: str, text: str) -> None:
    """Writes ``text`` to a temporary file in ``path``'s directory, then renames it over
    ``path``: readers see the old file or the new one, never a part."""
    directory = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=".", suffix=".tmp", dir=directory)
    try:
        with os.fdopen(fd, "w", newline="") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def label_all(
    dirs: Union[_Path, Sequence[_Path]],
    model: Any,
    repr: str = "dgli",
    *,
    image_size: int = 64,
    suffix: str = ".labels.csv",
) -> List[str]:
    """Labels every frame of every recording in ``dirs`` with ``model`` (trained on
    ``repr`` features, e.g. by :func:`fit` on :func:`dataset`), writing one CSV beside
    each recording (:func:`labels_path`; columns ``frame,time_s,label``), atomically.
    Recordings that do not follow a path are labelled too: the model needs no path.

    Returns the paths written, in the recordings' order.
    """
    paths = _paths(dirs)
    feats = _native.extract_dgli(paths, repr=_repr(repr), image_size=image_size)
    files = list(feats["files"])
    outputs = [labels_path(f, suffix) for f in files]
    inputs = {os.path.realpath(f) for f in files}
    for out in outputs:
        if os.path.realpath(out) in inputs:
            raise ValueError(f"{out}: refusing to overwrite an input recording")
    recording = feats["recording"]
    predicted = predict(model, feats["features"])
    for k, out in enumerate(outputs):
        rows = np.flatnonzero(recording == k)
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(["frame", "time_s", "label"])
        for r in rows:
            w.writerow([int(feats["frame"][r]), _float(float(feats["time"][r])), predicted[r]])
        _write_atomically(out, buf.getvalue())
    return outputs


def _float(v: float) -> str:
    """The shortest text that reads back as ``v``."""
    return float.__repr__(v)
