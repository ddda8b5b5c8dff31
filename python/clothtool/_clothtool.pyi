"""Type stubs of the native module ``clothtool._clothtool`` (checked against it by
crates/py/tests/test_stubs.py)."""

import os
from typing import Any, Dict, Iterator, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

_Path = Union[str, "os.PathLike[str]"]
_Positions = Union[npt.NDArray[np.float32], npt.NDArray[np.float64], Sequence[Any]]

def version() -> str: ...

class ClothtoolError(Exception): ...
class DatasetError(ClothtoolError): ...
class DgliError(ClothtoolError): ...
class FeatureError(ClothtoolError): ...
class SimError(ClothtoolError): ...
class TraceError(ClothtoolError): ...

class Recording:
    """A whole recording as numpy arrays, frame axis first (F frames, N particles)."""

    def __init__(
        self,
        header: dict[str, Any],
        positions: npt.ArrayLike,
        *,
        times: Optional[npt.ArrayLike] = None,
        t_ns: Optional[npt.ArrayLike] = None,
        index: Optional[npt.ArrayLike] = None,
        triangles: Optional[npt.ArrayLike] = None,
        controller_positions: Optional[npt.ArrayLike] = None,
        controller_orientations: Optional[npt.ArrayLike] = None,
        triggers: Optional[npt.ArrayLike] = None,
        buttons: Optional[npt.ArrayLike] = None,
        trackpad_axes: Optional[npt.ArrayLike] = None,
        grasp_positions: Optional[npt.ArrayLike] = None,
        grasp_orientations: Optional[npt.ArrayLike] = None,
        grasped: Optional[npt.ArrayLike] = None,
    ) -> None: ...
    @property
    def header(self) -> dict[str, Any]: ...
    @property
    def index(self) -> npt.NDArray[np.uint32]:
        """(F,) uint32 frame indices."""
    @property
    def t_ns(self) -> npt.NDArray[np.uint64]:
        """(F,) uint64 nanoseconds since the start."""
    @property
    def times(self) -> npt.NDArray[np.float64]:
        """(F,) float64 seconds since the start."""
    @property
    def positions(self) -> npt.NDArray[np.float32]:
        """(F, N, 3) float32 particle positions, metres."""
    @property
    def controller_positions(self) -> npt.NDArray[np.float32]:
        """(F, 2, 3) float32; controller 0 left, 1 right."""
    @property
    def controller_orientations(self) -> npt.NDArray[np.float32]:
        """(F, 2, 4) float32 quaternions x, y, z, w."""
    @property
    def triggers(self) -> npt.NDArray[np.float32]:
        """(F, 2) float32 in 0..1."""
    @property
    def buttons(self) -> npt.NDArray[np.bool_]:
        """(F, 2, 3) bool: grip, trackpad, tracked."""
    @property
    def trackpad_axes(self) -> npt.NDArray[np.float32]:
        """(F, 2, 2) float32 in -1..1."""
    @property
    def grasp_positions(self) -> npt.NDArray[np.float32]:
        """(F, 8, 3) float32."""
    @property
    def grasp_orientations(self) -> npt.NDArray[np.float32]:
        """(F, 8, 4) float32 quaternions x, y, z, w."""
    @property
    def grasped(self) -> npt.NDArray[np.int8]:
        """(F, 8) int8: 0 none, 1 left, 2 right."""
    @property
    def triangles(self) -> npt.NDArray[np.uint32]:
        """(T, 3) uint32 particle indices."""
    @property
    def grid(self) -> Tuple[int, int]: ...
    @property
    def particle_count(self) -> int: ...
    def __len__(self) -> int: ...

class Frame:
    """One frame (N particles), arrays without the frame axis."""

    @property
    def index(self) -> int: ...
    @property
    def t_ns(self) -> int: ...
    @property
    def time(self) -> float: ...
    @property
    def positions(self) -> npt.NDArray[np.float32]:
        """(N, 3) float32."""
    @property
    def controller_positions(self) -> npt.NDArray[np.float32]:
        """(2, 3) float32."""
    @property
    def controller_orientations(self) -> npt.NDArray[np.float32]:
        """(2, 4) float32."""
    @property
    def triggers(self) -> npt.NDArray[np.float32]:
        """(2,) float32."""
    @property
    def buttons(self) -> npt.NDArray[np.bool_]:
        """(2, 3) bool: grip, trackpad, tracked."""
    @property
    def trackpad_axes(self) -> npt.NDArray[np.float32]:
        """(2, 2) float32."""
    @property
    def grasp_positions(self) -> npt.NDArray[np.float32]:
        """(8, 3) float32."""
    @property
    def grasp_orientations(self) -> npt.NDArray[np.float32]:
        """(8, 4) float32."""
    @property
    def grasped(self) -> npt.NDArray[np.int8]:
        """(8,) int8: 0 none, 1 left, 2 right."""

class FrameIterator:
    @property
    def header(self) -> dict[str, Any]: ...
    def __iter__(self) -> Iterator[Frame]: ...
    def __next__(self) -> Frame: ...

def read(path: _Path, layout: Optional[_Path] = None) -> Recording: ...
def write(path: _Path, recording: Recording) -> None: ...
def iter_frames(path: _Path) -> FrameIterator: ...
def graph_sequences(
    labels: Optional[_Path] = None,
    grasp_types: Optional[_Path] = None,
    graph: Optional[_Path] = None,
) -> List[Dict[str, Any]]: ...
def label_names(labels: Optional[_Path] = None) -> List[str]: ...
def gli(
    a: Sequence[float],
    b: Sequence[float],
    c: Sequence[float],
    d: Sequence[float],
    *,
    normalized: bool = False,
) -> float: ...
def dgli(
    positions: _Positions,
    grid: Optional[Tuple[int, int]] = None,
    *,
    method: str = "fd",
    offset: int = 1,
    normalized: bool = False,
    eps: Optional[float] = None,
) -> npt.NDArray[np.float64]:
    """(28,) float64 for (N, 3) positions, (F, 28) for (F, N, 3)."""

def border(grid: Tuple[int, int]) -> npt.NDArray[np.uint32]: ...
def segments(grid: Tuple[int, int], offset: int = 1) -> npt.NDArray[np.uint32]: ...
def pairs() -> npt.NDArray[np.int64]: ...
def normalized_border(
    positions: _Positions, grid: Tuple[int, int]
) -> npt.NDArray[np.float64]: ...
def border_image(
    positions: _Positions,
    grid: Tuple[int, int],
    *,
    size: int = 64,
    x_range: Tuple[float, float] = (-0.5, 0.5),
    y_range: Tuple[float, float] = (-0.5, 0.5),
    line_width: float = 1.0,
) -> npt.NDArray[np.uint8]: ...
def collect_recordings(paths: Sequence[_Path], *, all_formats: bool = False) -> list[str]: ...
def extract_dgli(
    paths: Union[_Path, Sequence[_Path]],
    threads: Optional[int] = None,
    *,
    repr: str = "dgli",
    method: str = "fd",
    offset: int = 1,
    eps: Optional[float] = None,
    image_size: int = 64,
    errors: str = "raise",
    all_formats: bool = False,
) -> dict[str, Any]:
    """Keys: recording (R,) uint32, frame (R,) uint32, time (R,) float64, grasp_state (R,)
    int8, features (R, W) float64, columns list[str], files list[str], failures
    list[tuple[str, str]]."""

def forest_predict(model: _Path, features: npt.NDArray[np.float64]) -> list[str]: ...
def write_frame_labels(
    recording: _Path,
    frames: Sequence[int],
    labels: Sequence[str],
    *,
    overwrite: bool = False,
    metadata: Optional[dict[str, str]] = None,
) -> list[str]: ...
def label_frames(
    paths: Union[_Path, Sequence[_Path]],
    *,
    min_grasp: Optional[float] = None,
    min_travel: Optional[float] = None,
    still: Optional[float] = None,
    flat_frames: Optional[int] = None,
    labels: Optional[_Path] = None,
    grasp_types: Optional[_Path] = None,
    graph: Optional[_Path] = None,
    errors: str = "raise",
    all_formats: bool = False,
    signatures: bool = False,
) -> dict[str, Any]:
    """Keys: recording (R,) uint32, frame (R,) uint32, interval (R,) uint32, label
    list[str], files list[str], label_names list[str], excluded list[tuple[str, str]],
    failures list[tuple[str, str]], summary dict[str, int]; signature list[str] with
    signatures=True."""

class Trace:
    """A controller trace: S samples of both controllers (0 left, 1 right)."""

    @staticmethod
    def read(path: _Path) -> "Trace": ...
    @staticmethod
    def from_arrays(
        times: npt.ArrayLike,
        positions: npt.ArrayLike,
        *,
        orientations: Optional[npt.ArrayLike] = None,
        triggers: Optional[npt.ArrayLike] = None,
        buttons: Optional[npt.ArrayLike] = None,
        line_pinch: Optional[npt.ArrayLike] = None,
    ) -> "Trace": ...
    @staticmethod
    def builtin(
        name: str, scene: str = "napkin", seed: Optional[int] = None, *, max_offset: float = 0.15
    ) -> "Trace": ...
    def write(self, path: _Path) -> None: ...
    @property
    def times(self) -> npt.NDArray[np.float64]:
        """(S,) float64 seconds."""
    @property
    def positions(self) -> npt.NDArray[np.float32]:
        """(S, 2, 3) float32 metres."""
    @property
    def orientations(self) -> npt.NDArray[np.float32]:
        """(S, 2, 4) float32 quaternions x, y, z, w."""
    @property
    def triggers(self) -> npt.NDArray[np.float32]:
        """(S, 2) float32 in 0..1."""
    @property
    def buttons(self) -> npt.NDArray[np.bool_]:
        """(S, 2, 3) bool: grip, trackpad, tracked."""
    @property
    def line_pinch(self) -> npt.NDArray[np.bool_]:
        """(S, 2) bool."""
    @property
    def duration(self) -> float: ...
    def __len__(self) -> int: ...

def simulate(
    trace: Union[Trace, _Path, None] = None,
    scene: str = "napkin",
    seed: Optional[int] = None,
    *,
    max_offset: float = 0.15,
    rate_hz: float = 10.0,
    duration: Optional[float] = None,
    substeps: Optional[int] = None,
    iterations: Optional[int] = None,
) -> Recording: ...

# `clothtool generate` (defaults are the CLI's; crates/py/tests/test_generate.py checks them
# against `clothtool generate --help`).
def generate_plan(
    out: Optional[_Path] = None,
    *,
    reps: int = 3,
    extra: int = 66,
    seed: int = 0,
    format: str = "xml",
    randomize_pose: bool = False,
    count: int = 81,
    scene: str = "napkin",
    rate: float = 10.0,
    labels: Optional[_Path] = None,
    grasp_types: Optional[_Path] = None,
    graph: Optional[_Path] = None,
) -> List[Dict[str, Any]]:
    """One dict per planned demonstration: index, file, sequence, codes, path, seed,
    repetition, grasps, folds, pose."""

def generate(
    out: _Path,
    *,
    reps: int = 3,
    extra: int = 66,
    seed: int = 0,
    format: str = "xml",
    randomize_pose: bool = False,
    count: int = 81,
    scene: str = "napkin",
    rate: float = 10.0,
    threads: Optional[int] = None,
    progress: bool = False,
    labels: Optional[_Path] = None,
    grasp_types: Optional[_Path] = None,
    graph: Optional[_Path] = None,
) -> List[Dict[str, Any]]:
    """One row per demonstration: file, sequence, codes, path, seed, repetition,
    corrected, reached, missed (the manifest's columns; missed is "" when every state was
    reached, else why), recording, skipped, duration, error, manipulations."""

def generate_one(
    out: _Path,
    index: int,
    *,
    reps: int = 3,
    extra: int = 66,
    seed: int = 0,
    format: str = "xml",
    randomize_pose: bool = False,
    count: int = 81,
    scene: str = "napkin",
    rate: float = 10.0,
    threads: Optional[int] = None,
    labels: Optional[_Path] = None,
    grasp_types: Optional[_Path] = None,
    graph: Optional[_Path] = None,
) -> Dict[str, Any]: ...
def write_generate_manifest(
    out: _Path,
    rows: Sequence[Dict[str, Any]],
    *,
    reps: int = 3,
    extra: int = 66,
    seed: int = 0,
    format: str = "xml",
    randomize_pose: bool = False,
    count: int = 81,
    scene: str = "napkin",
    rate: float = 10.0,
    labels: Optional[_Path] = None,
    grasp_types: Optional[_Path] = None,
    graph: Optional[_Path] = None,
) -> str: ...
def generate_summary(rows: Sequence[Dict[str, Any]]) -> str: ...
