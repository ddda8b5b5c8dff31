"""Log clothtool recordings to the Rerun viewer or to an ``.rrd`` file.

Needs the optional extra: ``pip install .[rerun]`` (the ``rerun-sdk`` package, Python 3.10+).
Nothing else in clothtool imports Rerun. docs/rerun.md has the whole picture.

>>> import rerun as rr                                              # doctest: +SKIP
>>> import clothtool.rerun
>>> clothtool.rerun.save("clothtool-demo/corner_fold.xml", "fold.rrd", dgli=True)  # doctest: +SKIP
>>> stream = rr.RecordingStream("clothtool"); stream.spawn()        # doctest: +SKIP
>>> clothtool.rerun.log("clothtool-demo/corner_fold.xml", stream)   # doctest: +SKIP

From the command line::

    python -m clothtool.rerun clothtool-demo/corner_fold.xml --save fold.rrd --dgli
    python -m clothtool.rerun clothtool-demo/corner_fold.xml --spawn
    python -m clothtool.rerun recordings/ --connect rerun+http://127.0.0.1:9876/proxy

What is logged, by entity path. Every per-frame entity sits on two time lines: ``time``
(a duration since the recording's start, from ``t_ns``) and ``frame`` (the stored index).

- ``world``: static view coordinates from the header's up axis.
- ``world/table``: a static slab whose top face is the plane up = 0.
- ``world/cloth``: ``Mesh3D``; triangle indices, face rendering (both sides) and albedo
  static; vertex positions, normals and colours per frame (the particles of held grasp
  points in the holder's colour).
- ``world/controllers/left``, ``.../right``: ``Transform3D`` per frame (translation and
  quaternion), static ``TransformAxes3D``.
- ``controllers/trigger``: ``Scalars``, 2 series (left, right), 0..1.
- ``world/grasp_points``: ``Points3D``, the 8 grasp points per frame, labelled, coloured
  by holder.
- ``grasp/holder``: ``Scalars``, one series per grasp point: 0 none, 1 left, 2 right;
  ``grasp/any_held``: 1 while any grasp point is held.
- ``dgli`` (``dgli=True``): ``Scalars``, 28 series ``d_i_j``, :func:`clothtool.dgli` of
  every frame in 1/m (NaN, a singular pair, is a gap).
- ``labels`` (with labels): ``TextLog``, each labelled frame's label.
- ``recording``: static ``TextDocument``: cloth, sampling, task and its intended path.

Per-frame data goes through Rerun's columnar API (``send_columns``) in batches of
``batch_frames`` frames: one call per entity per batch, never one call per frame.
"""

from __future__ import annotations

import argparse
import csv
import os
import shutil
import sys
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Union

import numpy as np

try:
    import rerun as rr
    import rerun.blueprint as rrb
except ImportError as _err:  # pragma: no cover - exercised by a subprocess test
    raise ImportError(
        "clothtool.rerun needs the Rerun SDK, which is not installed: "
        "pip install .[rerun] (from the clothtool checkout; Python 3.10+), "
        "or pip install 'rerun-sdk>=0.46,<0.47'"
    ) from _err

import clothtool

PathLike = Union[str, "os.PathLike[str]"]
Labels = Union[PathLike, Sequence[Optional[str]], Mapping[int, str], None]

__all__ = ["log", "save", "spawn", "connect", "blueprint", "read_labels", "main", "APPLICATION_ID"]

APPLICATION_ID = "clothtool"
"""The Rerun application id of the streams this module creates."""

DEFAULT_URL = "rerun+http://127.0.0.1:9876/proxy"
"""Where :func:`connect` sends by default: a viewer on this machine's default port."""

# Colours as 0xRRGGBBAA. Held particles use the same orange as the Foxglove `/cloth` channel.
_CLOTH = 0x4C84D9FF
_HOLDER_COLORS = np.array(
    [0x9A9A9AFF, 0xF28C28FF, 0xD6337FFF], dtype=np.uint32
)  # none, left, right
_TABLE = 0x8B6B4AFF
_CONTROLLER_NAMES = ("left", "right")


def log(
    recording_or_path: Union["clothtool.Recording", PathLike],
    recording_stream: Optional["rr.RecordingStream"] = None,
    *,
    dgli: bool = False,
    labels: Labels = None,
    batch_frames: int = 256,
) -> "rr.RecordingStream":
    """Logs one recording to a Rerun recording stream and returns the stream.

    ``recording_or_path`` is a :class:`clothtool.Recording` or the path of a recording
    (``.xml`` or ``.mcap``, read with :func:`clothtool.read`). ``recording_stream`` is where
    the data goes; ``None`` means the active Rerun recording (the one ``rr.init`` made).

    ``dgli=True`` also logs the 28 dGLI coordinates of every frame (:func:`clothtool.dgli`).
    ``labels`` gives each frame's semantic label: a sequence of ``len(recording)`` strings
    (``None`` or ``""`` for unlabelled frames), a mapping from frame index to label, or the
    path of a CSV file with ``frame`` and ``label`` columns (see :func:`read_labels`; its
    rows for this recording's path are used when it has a ``recording`` column).

    Raises ``ValueError`` for labels that do not fit the recording, ``RuntimeError`` when
    ``recording_stream`` is ``None`` and no Rerun recording is active, and clothtool's
    errors (``clothtool.DatasetError``) for a recording that cannot be read.
    """
    if batch_frames < 1:
        raise ValueError(f"batch_frames must be at least 1, got {batch_frames}")
    rec = (
        recording_or_path
        if isinstance(recording_or_path, clothtool.Recording)
        else clothtool.read(recording_or_path)
    )
    stream = _resolve_stream(recording_stream)
    source = (
        None
        if isinstance(recording_or_path, clothtool.Recording)
        else os.fspath(recording_or_path)
    )
    frame_labels = _frame_labels(labels, rec, source)
    header = rec.header

    _log_static(rec, header, stream)
    if dgli:
        _static(stream, "dgli", rr.SeriesLines(names=_dgli_names()))

    frames = len(rec)
    dgli_values = clothtool.dgli(rec.positions, grid=rec.grid) if dgli and frames else None
    holders = _particle_holders(header, rec.particle_count)
    for start in range(0, frames, batch_frames):
        batch = slice(start, min(start + batch_frames, frames))
        _log_batch(rec, batch, holders, dgli_values, stream)
    if frame_labels is not None:
        _log_labels(rec, frame_labels, stream)
    return stream


def save(
    recordings: Union[
        "clothtool.Recording", PathLike, Sequence[Union["clothtool.Recording", PathLike]]
    ],
    path: PathLike,
    *,
    dgli: bool = False,
    labels: Labels = None,
    batch_frames: int = 256,
    recording_id: Optional[str] = None,
) -> Path:
    """Writes recordings to one ``.rrd`` file, atomically; returns its path.

    Several recordings go into one Rerun recording, each under its own entity prefix
    (``/<file stem>/world/cloth`` and so on) on shared time lines; one recording is logged
    at the root. The file is written to a temporary name beside ``path`` and renamed into
    place when complete, so a failure never leaves a half-written ``.rrd``. ``labels``
    applies to a single recording only. ``recording_id`` defaults to the file stem of
    ``path``.
    """
    items = _as_list(recordings)
    if not items:
        raise ValueError("no recordings to save")
    if labels is not None and len(items) != 1:
        raise ValueError("labels= applies to a single recording; log several one at a time")
    target = Path(path)
    tmp = target.with_name(f".{target.name}.tmp-{os.getpid()}")
    stream = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id or target.stem)
    layout = blueprint(_prefixes(items), dgli=dgli, labels=labels is not None)
    try:
        stream.save(tmp, default_blueprint=layout)
        _log_many(items, stream, dgli=dgli, labels=labels, batch_frames=batch_frames)
        stream.flush()
        stream.disconnect()
        os.replace(tmp, target)
    except BaseException:
        stream.disconnect()
        tmp.unlink(missing_ok=True)
        raise
    return target


def spawn(
    recordings: Union[
        "clothtool.Recording", PathLike, Sequence[Union["clothtool.Recording", PathLike]]
    ],
    *,
    dgli: bool = False,
    labels: Labels = None,
    batch_frames: int = 256,
    port: int = 9876,
) -> "rr.RecordingStream":
    """Starts a Rerun viewer on ``port`` (or uses the one already listening there) and logs
    recordings to it, with the layout of :func:`blueprint`. Returns the stream, flushed."""
    return _live(recordings, ("spawn", port), dgli=dgli, labels=labels, batch_frames=batch_frames)


def connect(
    recordings: Union[
        "clothtool.Recording", PathLike, Sequence[Union["clothtool.Recording", PathLike]]
    ],
    url: str = DEFAULT_URL,
    *,
    dgli: bool = False,
    labels: Labels = None,
    batch_frames: int = 256,
) -> "rr.RecordingStream":
    """Logs recordings to a running Rerun viewer or server at ``url`` (gRPC, e.g.
    ``rerun+http://127.0.0.1:9876/proxy``). Returns the stream, flushed."""
    return _live(recordings, ("connect", url), dgli=dgli, labels=labels, batch_frames=batch_frames)


def _live(
    recordings: Any, sink: "tuple[str, Any]", *, dgli: bool, labels: Labels, batch_frames: int
) -> Any:
    items = _as_list(recordings)
    if not items:
        raise ValueError("no recordings to log")
    if labels is not None and len(items) != 1:
        raise ValueError("labels= applies to a single recording; log several one at a time")
    layout = blueprint(_prefixes(items), dgli=dgli, labels=labels is not None)
    stream = rr.RecordingStream(APPLICATION_ID, recording_id=_recording_id(items))
    kind, where = sink
    if kind == "spawn":
        rr.spawn(port=where, default_blueprint=layout, recording=stream, executable_path=_viewer())
    else:
        stream.connect_grpc(where, default_blueprint=layout)
    _log_many(items, stream, dgli=dgli, labels=labels, batch_frames=batch_frames)
    stream.flush()
    return stream


def _viewer() -> Optional[str]:
    """The viewer rerun-sdk ships (``rerun_cli/rerun``) when ``rerun`` is not on PATH, as in
    a virtual environment that is not activated; None lets Rerun search PATH."""
    if shutil.which("rerun"):
        return None
    try:
        import rerun_cli
    except ImportError:
        return None
    bundled = Path(rerun_cli.__file__).parent / ("rerun.exe" if os.name == "nt" else "rerun")
    return str(bundled) if bundled.is_file() else None


def _recording_id(items: List[Any]) -> Optional[str]:
    """The file stem of a single recording path, else None (a fresh id)."""
    if len(items) == 1 and not isinstance(items[0], clothtool.Recording):
        return Path(items[0]).stem
    return None


def blueprint(
    prefixes: Sequence[str] = ("",), *, dgli: bool = False, labels: bool = False
) -> "rrb.Blueprint":
    """The viewer layout :func:`save` and :func:`spawn` send: a 3D view of the cloth beside
    plots of the triggers, the grasp holders and (``dgli=True``) the dGLI coordinates, and
    the recording's description (and ``labels=True``: its labels) below them.

    ``prefixes`` are the entity prefixes of the recordings (``""`` for one logged at the
    root); several get one tab each. Pass the result to ``rr.send_blueprint`` when you log
    with :func:`log` into a stream of your own.
    """

    def layout(prefix: str) -> "rrb.Container":
        plots: List[Any] = [
            rrb.TimeSeriesView(origin=f"{prefix}/controllers", name="trigger (0..1)"),
            rrb.TimeSeriesView(
                origin=f"{prefix}/grasp", name="grasp holder (0 none, 1 left, 2 right)"
            ),
        ]
        if dgli:
            plots.append(rrb.TimeSeriesView(origin=f"{prefix}/dgli", name="dGLI (1/m)"))
        notes: List[Any] = [rrb.TextDocumentView(origin=f"{prefix}/recording", name="recording")]
        if labels:
            notes.append(rrb.TextLogView(origin=f"{prefix}/labels", name="labels"))
        plots.append(rrb.Tabs(*notes) if len(notes) > 1 else notes[0])
        name = prefix.strip("/") or "cloth"
        return rrb.Horizontal(
            rrb.Spatial3DView(origin=f"{prefix}/world", name=name),
            rrb.Vertical(*plots),
            column_shares=[3, 2],
            name=name,
        )

    views = [layout(p) for p in prefixes]
    root = views[0] if len(views) == 1 else rrb.Tabs(*views)
    return rrb.Blueprint(
        root,
        rrb.TimePanel(timeline="time"),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
    )


def read_labels(path: PathLike, recording: Optional[str] = None) -> Dict[int, str]:
    """Reads per-frame labels from a CSV file whose header row names ``frame`` and ``label``.

    A ``recording`` column (as in a table of several recordings) selects rows: with
    ``recording=None`` the file may name only one recording; otherwise the rows kept are
    those whose value equals ``recording``, its file name or its stem. Other columns
    (``interval``, ...) are ignored. Raises ``ValueError`` naming the file and line of a
    malformed row, a frame labelled twice, or a selection that matches no row.
    """
    wanted = None
    if recording is not None:
        wanted = {str(recording), Path(recording).name, Path(recording).stem}
    rows: List[tuple] = []  # (line, row)
    seen_recordings: List[str] = []
    with open(path, newline="", encoding="utf-8") as f:
        reader = csv.DictReader(f)
        columns = set(reader.fieldnames or [])
        missing = {"frame", "label"} - columns
        if missing:
            raise ValueError(f"{path}:1: labels CSV lacks column(s) {', '.join(sorted(missing))}")
        for row in reader:
            if "recording" in columns:
                name = row["recording"] or ""
                if name not in seen_recordings:
                    seen_recordings.append(name)
                if wanted is not None and not ({name, Path(name).name, Path(name).stem} & wanted):
                    continue
            rows.append((reader.line_num, row))
    if wanted is None and len(seen_recordings) > 1:
        raise ValueError(
            f"{path}: labels of {len(seen_recordings)} recordings "
            f"({', '.join(seen_recordings[:3])}{', ...' if len(seen_recordings) > 3 else ''}); "
            "say which one (recording=)"
        )
    if wanted is not None and seen_recordings and not rows:
        raise ValueError(f"{path}: no rows for recording {recording}")
    labels: Dict[int, str] = {}
    lines: Dict[int, int] = {}
    for line, row in rows:
        try:
            frame = int(row["frame"])
        except (TypeError, ValueError):
            raise ValueError(f"{path}:{line}: frame {row['frame']!r} is not an integer") from None
        if frame in labels:
            raise ValueError(
                f"{path}:{line}: frame {frame} is labelled twice (line {lines[frame]})"
            )
        labels[frame], lines[frame] = row["label"], line
    return labels


# --- internals ------------------------------------------------------------------------


def _as_list(recordings: Any) -> List[Any]:
    if isinstance(recordings, (str, os.PathLike, clothtool.Recording)):
        return [recordings]
    return list(recordings)


def _prefixes(items: List[Any]) -> List[str]:
    if len(items) == 1:
        return [""]
    return ["/" + rr.escape_entity_path_part(name) for name in _unique_names(items)]


def _log_many(
    items: List[Any],
    stream: "rr.RecordingStream",
    *,
    dgli: bool,
    labels: Labels,
    batch_frames: int,
) -> None:
    if len(items) == 1:
        log(items[0], stream, dgli=dgli, labels=labels, batch_frames=batch_frames)
        return
    names = _unique_names(items)
    for name, item in zip(names, items):
        prefixed = _PrefixedStream(stream, name)
        log(item, prefixed, dgli=dgli, batch_frames=batch_frames)  # type: ignore[arg-type]


def _unique_names(items: List[Any]) -> List[str]:
    """Entity prefixes: file stems, file names where stems clash, then a counter."""
    stems = [
        Path(item).stem if not isinstance(item, clothtool.Recording) else f"recording_{k}"
        for k, item in enumerate(items)
    ]
    names: List[str] = []
    for item, stem in zip(items, stems):
        base = stem
        if stems.count(stem) > 1 and not isinstance(item, clothtool.Recording):
            base = Path(item).name
        name, n = base, 1
        while name in names:
            n += 1
            name = f"{base}_{n}"
        names.append(name)
    return names


class _PrefixedStream:
    """A recording stream whose entity paths all start with ``/<prefix>``."""

    def __init__(self, stream: "rr.RecordingStream", prefix: str) -> None:
        self.stream = stream
        self.prefix = "/" + rr.escape_entity_path_part(prefix)


def _resolve_stream(stream: Any) -> Any:
    if stream is None:
        active = rr.get_data_recording()
        if active is None:
            raise RuntimeError(
                "no active Rerun recording: call rr.init(...) (and rr.save/rr.spawn) first, "
                "or pass recording_stream="
            )
        return active
    return stream


def _target(stream: Any, entity: str) -> "tuple[Any, str]":
    if isinstance(stream, _PrefixedStream):
        return stream.stream, f"{stream.prefix}/{entity}"
    return stream, entity


def _static(stream: Any, entity: str, archetype: Any) -> None:
    target, path = _target(stream, entity)
    # strict: a malformed batch raises here instead of becoming a warning and a gap.
    rr.log(path, archetype, static=True, recording=target, strict=True)


def _columns(stream: Any, entity: str, indexes: List[Any], columns: Any) -> None:
    target, path = _target(stream, entity)
    rr.send_columns(path, indexes=indexes, columns=columns, recording=target, strict=True)


def _up_axis(header: Mapping[str, Any]) -> str:
    up = str(header.get("up_axis", "z")).lower()
    return up if up in ("y", "z") else "z"


def _grasp_points(header: Mapping[str, Any]) -> List[Mapping[str, Any]]:
    points = header.get("grasp_points") or []
    return [p for p in points if isinstance(p, Mapping)]


def _grasp_point_names(header: Mapping[str, Any], count: int) -> List[str]:
    names = [str(p.get("name", "")) for p in _grasp_points(header)]
    if len(names) != count or not all(names):
        return [f"g{k}" for k in range(count)]
    return names


def _particle_holders(header: Mapping[str, Any], particles: int) -> List[np.ndarray]:
    """For each grasp point in header order, the particle indices it holds."""
    holders = []
    for point in _grasp_points(header):
        ids = np.asarray(point.get("particles", []), dtype=np.int64).reshape(-1)
        holders.append(ids[(ids >= 0) & (ids < particles)])
    return holders


def _log_static(rec: "clothtool.Recording", header: Mapping[str, Any], stream: Any) -> None:
    up = _up_axis(header)
    _static(
        stream,
        "world",
        rr.ViewCoordinates.RIGHT_HAND_Y_UP if up == "y" else rr.ViewCoordinates.RIGHT_HAND_Z_UP,
    )
    _static(stream, "world/table", _table(rec, up))
    _static(
        stream,
        "world/cloth",
        rr.Mesh3D.from_fields(
            triangle_indices=np.ascontiguousarray(rec.triangles, dtype=np.uint32),
            face_rendering=rr.components.MeshFaceRendering.DoubleSided,
            albedo_factor=_CLOTH,
        ),
    )
    for name in _CONTROLLER_NAMES:
        _static(
            stream,
            f"world/controllers/{name}",
            rr.TransformAxes3D(axis_length=0.06, show_frame=False),
        )
    _static(
        stream,
        "controllers/trigger",
        rr.SeriesLines(names=list(_CONTROLLER_NAMES), colors=_HOLDER_COLORS[1:]),
    )
    names = _grasp_point_names(header, rec.grasp_positions.shape[1])
    _static(
        stream,
        "world/grasp_points",
        rr.Points3D.from_fields(labels=names, radii=0.008, show_labels=True),
    )
    _static(stream, "grasp/holder", rr.SeriesLines(names=names))
    _static(stream, "grasp/any_held", rr.SeriesLines(names="any held"))
    _static(
        stream,
        "recording",
        rr.TextDocument(_describe(rec, header), media_type=rr.MediaType.MARKDOWN),
    )


def _table(rec: "clothtool.Recording", up: str) -> "rr.Boxes3D":
    """A 2 cm slab whose top face is the plane up = 0, 0.2 m wider than the cloth's reach."""
    up_axis = 1 if up == "y" else 2
    flat = [a for a in range(3) if a != up_axis]
    if len(rec):
        pos = rec.positions
        lo = np.nanmin(pos, axis=(0, 1)).astype(np.float64)
        hi = np.nanmax(pos, axis=(0, 1)).astype(np.float64)
    else:
        lo, hi = np.full(3, -0.5), np.full(3, 0.5)
    margin, thickness = 0.2, 0.02
    center, half = np.zeros(3), np.zeros(3)
    for a in flat:
        center[a] = 0.5 * (lo[a] + hi[a])
        half[a] = 0.5 * (hi[a] - lo[a]) + margin
    # The cloth rests on the table at its particle radius; keep the slab just below 0.
    center[up_axis] = -0.5 * thickness - 1e-4
    half[up_axis] = 0.5 * thickness
    return rr.Boxes3D(centers=[center], half_sizes=[half], colors=[_TABLE], fill_mode="solid")


def _dgli_names() -> List[str]:
    return [f"d_{int(i)}_{int(j)}" for i, j in np.asarray(clothtool.pairs())]


def _describe(rec: "clothtool.Recording", header: Mapping[str, Any]) -> str:
    cloth = header.get("cloth") or {}
    rows, cols = rec.grid
    lines = ["# clothtool recording", ""]
    size = cloth.get("size_m") or ["?", "?"]
    lines.append(
        f"- cloth: {cloth.get('name', 'cloth')}, {size[0]} x {size[1]} m, "
        f"{rows} x {cols} particles"
    )
    duration = f", {rec.times[-1]:.2f} s" if len(rec) else ""
    lines.append(f"- frames: {len(rec)}{duration}, {header.get('sample_rate_hz', '?')} Hz")
    task = header.get("task") or {}
    if task.get("sequence"):
        lines.append(f"- task: `{task['sequence']}`, repetition {task.get('repetition', '?')}")
    if task.get("path"):
        lines.append("- intended path: " + " -> ".join(str(s) for s in task["path"]))
    for key, value in task.get("tags") or []:
        lines.append(f"- {key}: {value}")
    return "\n".join(lines) + "\n"


def _log_batch(
    rec: "clothtool.Recording",
    batch: slice,
    holders: List[np.ndarray],
    dgli_values: Optional[np.ndarray],
    stream: Any,
) -> None:
    index = rec.index[batch]
    n = len(index)
    times = [
        rr.TimeColumn("time", duration=rec.t_ns[batch].astype("timedelta64[ns]")),
        rr.TimeColumn("frame", sequence=index.astype(np.int64)),
    ]
    particles = rec.particle_count
    grasped = rec.grasped[batch].astype(np.int64)

    positions = np.ascontiguousarray(rec.positions[batch], dtype=np.float32)
    colors = np.full((n, particles), _CLOTH, dtype=np.uint32)
    for k, ids in enumerate(holders):
        if k < grasped.shape[1] and ids.size:
            held = grasped[:, k] > 0
            colors[np.ix_(held, ids)] = _HOLDER_COLORS[np.clip(grasped[held, k], 0, 2)][:, None]
    _columns(
        stream,
        "world/cloth",
        times,
        rr.Mesh3D.columns(
            vertex_positions=positions.reshape(-1, 3),
            vertex_normals=vertex_normals(positions, rec.triangles).reshape(-1, 3),
            vertex_colors=colors.reshape(-1),
        ).partition([particles] * n),
    )

    for c, name in enumerate(_CONTROLLER_NAMES):
        _columns(
            stream,
            f"world/controllers/{name}",
            times,
            rr.Transform3D.columns(
                translation=rec.controller_positions[batch, c],
                quaternion=rec.controller_orientations[batch, c],
            ),
        )
    _columns(stream, "controllers/trigger", times, rr.Scalars.columns(scalars=rec.triggers[batch]))

    count = grasped.shape[1]
    _columns(
        stream,
        "world/grasp_points",
        times,
        rr.Points3D.columns(
            positions=rec.grasp_positions[batch].reshape(-1, 3),
            colors=_HOLDER_COLORS[np.clip(grasped, 0, 2)].reshape(-1),
        ).partition([count] * n),
    )
    _columns(stream, "grasp/holder", times, rr.Scalars.columns(scalars=grasped.astype(np.float64)))
    _columns(
        stream,
        "grasp/any_held",
        times,
        rr.Scalars.columns(scalars=(grasped > 0).any(axis=1).astype(np.float64)),
    )
    if dgli_values is not None:
        _columns(stream, "dgli", times, rr.Scalars.columns(scalars=dgli_values[batch]))


def vertex_normals(positions: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Unit vertex normals, (F, N, 3) float32, for (F, N, 3) positions and (T, 3) triangles.

    Each vertex gets the sum of its triangles' area-weighted normals (float32 cross products,
    summed in float64), so the shading shows folds and wrinkles; a vertex whose sum
    vanishes gets (0, 0, 0).
    """
    p = np.asarray(positions, dtype=np.float32)
    tri = np.asarray(triangles, dtype=np.intp)
    frames, count = p.shape[0], p.shape[1]
    a = p[:, tri[:, 0]]
    face = np.cross(p[:, tri[:, 1]] - a, p[:, tri[:, 2]] - a)  # (F, T, 3), |n| = 2 area
    # Scatter-add each face normal to its 3 corners, all frames at once.
    base = (np.arange(frames, dtype=np.intp) * count)[:, None]
    out = np.zeros((frames * count, 3), dtype=np.float64)
    for corner in range(3):
        slots = (base + tri[None, :, corner]).ravel()
        for axis in range(3):
            out[:, axis] += np.bincount(
                slots, weights=face[..., axis].ravel(), minlength=frames * count
            )
    out = out.reshape(frames, count, 3)
    length = np.sqrt(np.einsum("fnd,fnd->fn", out, out))[..., None]
    np.divide(out, length, out=out, where=length > 0)
    return out.astype(np.float32)


def _frame_labels(
    labels: Labels, rec: "clothtool.Recording", source: Optional[str]
) -> Optional[List[Optional[str]]]:
    """Labels aligned with the recording's frames (None where a frame has none)."""
    if labels is None:
        return None
    index = [int(i) for i in rec.index]
    if isinstance(labels, (str, os.PathLike)):
        labels = read_labels(labels, recording=source)
    if isinstance(labels, Mapping):
        known = set(index)
        unknown = sorted(int(f) for f in labels if int(f) not in known)
        if unknown:
            raise ValueError(
                f"labels name frame {unknown[0]}, which the recording does not have "
                f"(frames {index[0] if index else '-'}..{index[-1] if index else '-'})"
            )
        by_frame = {int(f): str(v) for f, v in labels.items()}
        return [by_frame.get(i) for i in index]
    values = list(labels)
    if len(values) != len(index):
        raise ValueError(f"labels has {len(values)} entries, the recording {len(index)} frames")
    return [None if v is None or v == "" else str(v) for v in values]


def _log_labels(rec: "clothtool.Recording", labels: List[Optional[str]], stream: Any) -> None:
    keep = np.array([v is not None for v in labels], dtype=bool)
    if not keep.any():
        return
    times = [
        rr.TimeColumn("time", duration=rec.t_ns[keep].astype("timedelta64[ns]")),
        rr.TimeColumn("frame", sequence=rec.index[keep].astype(np.int64)),
    ]
    text = [v for v in labels if v is not None]
    _columns(stream, "labels", times, rr.TextLog.columns(text=text))


# --- command line ---------------------------------------------------------------------


def main(argv: Optional[Sequence[str]] = None) -> int:
    """``python -m clothtool.rerun REC... [--save OUT.rrd | --spawn | --connect [URL]]``.

    Returns the exit code: 0 success, 1 error (2, usage, comes from argparse's exit).
    """
    parser = argparse.ArgumentParser(
        prog="python -m clothtool.rerun",
        description="Log clothtool recordings (.xml, .mcap, or folders of them) to the Rerun "
        "viewer or an .rrd file.",
    )
    parser.add_argument("recordings", nargs="+", metavar="REC", help="recording files or folders")
    sink = parser.add_mutually_exclusive_group()
    sink.add_argument("--save", metavar="OUT.rrd", help="write an .rrd file (atomically)")
    sink.add_argument(
        "--spawn", action="store_true", help="start a viewer and log to it (default)"
    )
    sink.add_argument(
        "--connect",
        nargs="?",
        const=DEFAULT_URL,
        metavar="URL",
        help=f"log to a running viewer or server (default URL {DEFAULT_URL})",
    )
    parser.add_argument("--dgli", action="store_true", help="also log the 28 dGLI coordinates")
    parser.add_argument(
        "--labels", metavar="CSV", help="per-frame labels (columns frame, label); one REC only"
    )
    parser.add_argument(
        "--batch-frames", type=int, default=256, metavar="N", help="frames per send_columns call"
    )
    args = parser.parse_intermixed_args(argv)  # REC... may follow the options too
    if args.batch_frames < 1:
        parser.error(f"--batch-frames must be at least 1, got {args.batch_frames}")
    try:
        paths = clothtool.collect_recordings(args.recordings)
    except Exception as err:  # noqa: BLE001 - reported as a CLI error
        print(f"error: {err}", file=sys.stderr)
        return 1
    if not paths:
        print(
            f"error: no .xml or .mcap recordings in {', '.join(args.recordings)}", file=sys.stderr
        )
        return 1
    if args.labels and len(paths) != 1:
        parser.error(f"--labels needs exactly one recording, got {len(paths)}")
    options = dict(dgli=args.dgli, labels=args.labels, batch_frames=args.batch_frames)
    try:
        if args.save:
            out = save(paths, args.save, **options)
            print(f"wrote {out} ({len(paths)} recording{'s' if len(paths) != 1 else ''})")
        else:
            stream = (
                connect(paths, args.connect, **options)
                if args.connect
                else spawn(paths, **options)
            )
            stream.disconnect()
    except (clothtool.ClothtoolError, OSError, ValueError, RuntimeError) as err:
        # RuntimeError: Rerun's own (no viewer executable, a sink that fails).
        print(f"error: {err}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
