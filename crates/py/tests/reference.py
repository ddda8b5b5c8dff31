"""A best-effort pure numpy dGLI pipeline (spec §1-§3): the independent check of the
bindings' values, and the baseline that the Rust speed is compared against."""

import xml.etree.ElementTree as ET

import numpy as np

EPS = 1e-5


def gli(a, b, c, d):
    """Signed solid angle Ω of segments AB, CD (Klenin-Langowski), vectorised over the
    leading axes; NaN for degenerate pairs."""
    r13, r14, r23, r24 = c - a, d - a, c - b, d - b

    def unit(x):
        with np.errstate(invalid="ignore", divide="ignore"):
            return x / np.linalg.norm(x, axis=-1, keepdims=True)

    n = [unit(np.cross(r13, r14)), unit(np.cross(r14, r24)),
         unit(np.cross(r24, r23)), unit(np.cross(r23, r13))]
    s = sum(np.arcsin(np.clip((n[k] * n[(k + 1) % 4]).sum(-1), -1, 1)) for k in range(4))
    return s * np.sign((np.cross(d - c, b - a) * r13).sum(-1))


def border(rows, cols):
    """Border traversal of a row-major grid (spec §3.1)."""
    out = [c for c in range(cols - 1)]
    out += [r * cols + cols - 1 for r in range(rows - 1)]
    out += [(rows - 1) * cols + c for c in range(cols - 1, 0, -1)]
    out += [r * cols for r in range(rows - 1, 0, -1)]
    return np.array(out)


def pairs():
    return [(i, j) for i in range(8) for j in range(i)]


def dgli_fd(positions, segments):
    """(F, 28) forward-difference dGLI of (F, N, 3) positions, `segments` (8, 2)."""
    p = np.asarray(positions, dtype=np.float64)
    ends = p[:, segments]  # (F, 8, 2, 3)
    lift = np.array([0.0, 0.0, EPS])
    out = np.empty((p.shape[0], 28))
    for k, (i, j) in enumerate(pairs()):
        a, b = ends[:, i, 0], ends[:, i, 1]
        c, d = ends[:, j, 0], ends[:, j, 1]
        out[:, k] = (gli(a, b + lift, c, d + lift) - gli(a, b, c, d)) / EPS
    return out


def extract_dgli(paths, segments):
    """The whole pipeline in Python: parse each XML positionally, then dgli_fd."""
    rows = []
    for path in paths:
        root = ET.parse(path).getroot()
        frames = [[[float(v[0].attrib[k]) for k in "xyz"] for v in f[11][0][0]]
                  for f in root[2]]
        rows.append(dgli_fd(np.array(frames, dtype=np.float32), segments))
    return np.concatenate(rows)
