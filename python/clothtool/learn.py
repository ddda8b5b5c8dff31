"""Cloth-state classifiers with scikit-learn, on clothtool's features and ground-truth labels.

The features come from :func:`clothtool.extract_dgli` and the labels from
:func:`clothtool.label_frames` (the Rust code behind ``clothtool extract-dgli`` and
``clothtool label``); this module joins them by (recording, frame) and hands plain numpy
arrays to scikit-learn, which no Rust crate knows about.

>>> from clothtool import learn                                         # doctest: +SKIP
>>> X, y, groups = learn.dataset(["demos/"], repr="dgli")               # doctest: +SKIP
>>> model = learn.fit(X, y)                                             # doctest: +SKIP
>>> learn.label_all(["demos/", "randomised/"], model)                   # doctest: +SKIP
>>> learn.export_model(model, "forest.json")     # clothtool serve --model  # doctest: +SKIP

Needs scikit-learn (``pip install clothtool[learn]``).
"""

from __future__ import annotations

import importlib
import json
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
    "export_model",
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
    """Where :func:`label_all` writes a recording's labels: beside it, its whole file
    name plus ``suffix`` (``a.mcap`` -> ``a.mcap.labels.csv``, and for MCAP recordings
    also ``a.mcap.labels.mcap``), so ``a.xml`` and ``a.mcap`` never collide."""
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
    overwrite: bool = False,
    all_formats: bool = False,
) -> List[str]:
    """Labels every frame of every recording in ``dirs`` with ``model`` (trained on
    ``repr`` features, e.g. by :func:`fit` on :func:`dataset`) and writes, beside each
    recording, ``NAME.labels.csv`` (columns ``recording,frame,time_s,label``; ``NAME``
    is the recording's file name) and, for MCAP recordings, ``NAME.labels.mcap``: a
    ``/labels`` channel, one JSON message ``{"timestamp", "frame", "label"}`` per frame
    at the frame's log time, that Foxglove shows when opened with the recording.
    Recordings that do not follow a path are labelled too: the model needs no path.

    ``model`` is any fitted estimator with ``predict`` (the predictions are scikit-learn's
    own), or the path of a model file from :func:`export_model` (evaluated in Rust, as
    ``clothtool label --model`` does). Each recording's files are written together,
    atomically (by :func:`clothtool.write_frame_labels`); the recordings are only read.
    An existing labels file raises ``FileExistsError`` unless ``overwrite=True``, and
    nothing is written then. A recording stored as XML and MCAP is labelled once (its
    MCAP copy) unless ``all_formats=True``.

    Returns the paths written, in the recordings' order.
    """
    paths = _paths(dirs)
    feats = _native.extract_dgli(
        paths, repr=_repr(repr), image_size=image_size, all_formats=all_formats
    )
    files = list(feats["files"])
    inputs = {os.path.realpath(f) for f in files}
    outputs = []
    for f in files:
        outputs.append(labels_path(f))
        if f.lower().endswith(".mcap"):
            outputs.append(labels_path(f, ".labels.mcap"))
    for out in outputs:
        if os.path.realpath(out) in inputs:
            raise ValueError(f"{out}: refusing to overwrite an input recording")
        if not overwrite and os.path.lexists(out):
            raise FileExistsError(f"{out}: exists; not replacing it (overwrite=True replaces it)")
    if isinstance(model, (str, os.PathLike)):
        predicted = np.asarray(_native.forest_predict(model, feats["features"]), dtype=object)
        metadata = {"model": os.fspath(model), "repr": repr}
    else:
        predicted = predict(model, feats["features"])
        metadata = {"model": f"{type(model).__module__}.{type(model).__qualname__}", "repr": repr}
    recording = feats["recording"]
    written: List[str] = []
    for k, f in enumerate(files):
        rows = np.flatnonzero(recording == k)
        written += _native.write_frame_labels(
            f,
            feats["frame"][rows].tolist(),
            [str(v) for v in predicted[rows]],
            overwrite=overwrite,
            metadata=metadata,
        )
    return written


#: ``format`` of a model file written by :func:`export_model`.
MODEL_FORMAT = "clothtool.forest"
#: ``version`` of the model files this module writes.
MODEL_VERSION = 1


def _tree_estimators(model: Any) -> Tuple[Any, List[Any]]:
    """The classifier at the end of ``model`` and its fitted decision trees."""
    from sklearn.ensemble import ExtraTreesClassifier, RandomForestClassifier
    from sklearn.pipeline import Pipeline
    from sklearn.tree import DecisionTreeClassifier

    if isinstance(model, Pipeline):
        for name, step in model.steps[:-1]:
            if step is not None and step != "passthrough":
                raise ValueError(
                    f"pipeline step {name!r} ({type(step).__name__}) transforms the features; "
                    "only a pipeline whose steps before the trees are 'passthrough' can be "
                    "exported (the Rust evaluator reads the representation as it is)"
                )
        model = model.steps[-1][1]
    if isinstance(model, (RandomForestClassifier, ExtraTreesClassifier)):
        trees = list(getattr(model, "estimators_", []))
    elif isinstance(model, DecisionTreeClassifier):
        trees = [model] if hasattr(model, "tree_") else []
    else:
        raise TypeError(
            f"cannot export a {type(model).__name__}: export_model writes random forests, "
            "extra trees and decision trees (classifiers)"
        )
    if not trees:
        raise ValueError(f"the {type(model).__name__} is not fitted")
    if getattr(model, "n_outputs_", 1) != 1:
        raise ValueError("only single-output classifiers can be exported")
    return model, trees


def export_model(model: Any, path: _Path, repr: str = "dgli", *, image_size: Optional[int] = None) -> str:
    """Writes a fitted scikit-learn tree classifier (``RandomForestClassifier``,
    ``ExtraTreesClassifier``, ``DecisionTreeClassifier``, or a ``Pipeline`` ending in
    one with only ``"passthrough"`` steps before it) to ``path`` as a model file that
    Rust evaluates (``clothtool serve --model``, ``clothtool label --model``,
    :func:`clothtool.forest_predict`), atomically. ``repr`` names the features it was
    trained on ("dgli", "border" or "image", with ``image_size`` for images).

    The file is JSON (``docs/labelling.md``, "Model files"): ``format``
    ("clothtool.forest"), ``version`` (1), ``repr``, ``image_size``, ``n_features``,
    ``classes`` (the labels in the model's order), ``estimator``, and ``trees``, each a
    list of ``nodes``: a split has ``feature``, ``threshold`` (go left when
    ``x <= threshold``), ``left`` and ``right`` (node indices, always after the node);
    every node has ``value`` (its class weights, in ``classes`` order). Returns the path.
    """
    _repr(repr)
    if repr == "image" and image_size is None:
        image_size = 64
    clf, trees = _tree_estimators(model)
    n_features = int(clf.n_features_in_)
    expected = {"dgli": 28, "image": (image_size or 0) ** 2}.get(repr)
    if expected is not None and n_features != expected:
        raise ValueError(
            f"the model takes {n_features} features, the {repr} representation has {expected}"
        )
    classes = [str(c) for c in clf.classes_]
    out_trees = []
    for est in trees:
        t = est.tree_
        nodes = []
        for i in range(t.node_count):
            node: Dict[str, Any] = {}
            left, right = int(t.children_left[i]), int(t.children_right[i])
            if left != -1:
                node.update(
                    feature=int(t.feature[i]),
                    threshold=float(t.threshold[i]),
                    left=left,
                    right=right,
                )
            node["value"] = [float(v) for v in t.value[i, 0, :]]
            nodes.append(node)
        out_trees.append({"nodes": nodes})
    doc = {
        "format": MODEL_FORMAT,
        "version": MODEL_VERSION,
        "repr": repr,
        "image_size": image_size if repr == "image" else None,
        "n_features": n_features,
        "classes": classes,
        "estimator": f"{type(clf).__module__}.{type(clf).__qualname__}",
        "trees": out_trees,
    }
    path = os.fspath(path)
    _write_atomically(path, json.dumps(doc, separators=(",", ":"), allow_nan=False) + "\n")
    return path
