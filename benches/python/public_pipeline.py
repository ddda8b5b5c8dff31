#!/usr/bin/env python3
"""The public CloSE dGLI pipeline, reimplemented for timing: ElementTree, positional access,
a Python loop over the 28 segment pairs with numpy per pair (arcsin Klenin-Langowski form).

    python3 benches/python/public_pipeline.py DIR_OR_FILES... [--repeat N] [--out FILE.npy]

Follows the description of the public code in the shared dGLI spec (sections 1.2, 2.4 and
3.4): `__evalWritheTwoSegments` computes the unsigned Klenin-Langowski area with four
arcsin terms of normalised cross products times the sign of ((D-C) x (B-A)) . (C-A);
`__dGLI_calc` lifts B and D by eps for the base and by eps again for the perturbed
configuration, (GLI(+2eps) - GLI(+eps)) / eps; NaN becomes -10; pairs are enumerated
i < j. Frames are read like the public loader: root[2][j][11][0][0][i][0] @ x, y, z.

Prints JSON: {"frames", "files", "best_s", "times_s"}. Needs numpy
(`python3 -m pip install numpy`). Used by `cargo bench --bench dgli`.
"""
import argparse
import json
import os
import sys
import time
import xml.etree.ElementTree as ET

import numpy as np

EPS = 1e-5


def load_positions(path):
    """All frames' vertex positions, positional access as in the public loader."""
    root = ET.parse(path).getroot()
    frames = []
    for frame in root[2]:
        verts = frame[11][0][0]
        frames.append(np.array([
            [float(v[0].attrib["x"]), float(v[0].attrib["y"]), float(v[0].attrib["z"])]
            for v in verts
        ]))
    return frames


def eval_writhe_two_segments(a, b, c, d):
    """Signed solid angle of AB, CD: Klenin-Langowski arcsin form, no clipping."""
    r13, r14, r23, r24 = c - a, d - a, c - b, d - b
    r12, r34 = b - a, d - c
    n1 = np.cross(r13, r14)
    n1 = n1 / np.linalg.norm(n1)
    n2 = np.cross(r14, r24)
    n2 = n2 / np.linalg.norm(n2)
    n3 = np.cross(r24, r23)
    n3 = n3 / np.linalg.norm(n3)
    n4 = np.cross(r23, r13)
    n4 = n4 / np.linalg.norm(n4)
    omega = (np.arcsin(np.dot(n1, n2)) + np.arcsin(np.dot(n2, n3))
             + np.arcsin(np.dot(n3, n4)) + np.arcsin(np.dot(n4, n1)))
    return omega * np.sign(np.dot(np.cross(r34, r12), r13))


def dgli_calc(a, b, c, d, eps=EPS):
    """The public double lift: base at +eps, perturbed at +2 eps; NaN -> -10."""
    lift = np.array([0.0, 0.0, eps])
    base = eval_writhe_two_segments(a, b + lift, c, d + lift)
    pert = eval_writhe_two_segments(a, b + 2 * lift, c, d + 2 * lift)
    value = (pert - base) / eps
    return -10.0 if np.isnan(value) else value


def border_indices(n):
    """Border of an n x n grid in the spec's order."""
    idx = [c for c in range(n - 1)]
    idx += [r * n + (n - 1) for r in range(n - 1)]
    idx += [(n - 1) * n + c for c in range(n - 1, 0, -1)]
    idx += [r * n for r in range(n - 1, 0, -1)]
    return idx


def segments(n, offset=1):
    """The 8 corner segments, [start, end] particle indices."""
    border = border_indices(n)
    length = len(border)
    out = []
    for k in range(4):
        q = k * (n - 1)
        nxt = q + n - 1
        out.append((border[(q + offset) % length], border[(q + offset + 1) % length]))
        out.append((border[(nxt - 1 - offset) % length], border[(nxt - offset) % length]))
    return out


def frame_dgli(pos, segs):
    """28 coordinates of one frame, pairs i < j as the public code enumerates them."""
    values = []
    for i in range(8):
        for j in range(i + 1, 8):
            a, b = pos[segs[i][0]], pos[segs[i][1]]
            c, d = pos[segs[j][0]], pos[segs[j][1]]
            values.append(dgli_calc(a, b, c, d))
    return values


def list_files(inputs):
    files = []
    for p in inputs:
        if os.path.isdir(p):
            files += [os.path.join(p, f) for f in sorted(os.listdir(p)) if f.endswith(".xml")]
        else:
            files.append(p)
    return files


def run(files):
    rows = []
    for path in files:
        frames = load_positions(path)
        n = int(round(len(frames[0]) ** 0.5))
        segs = segments(n)
        for pos in frames:
            rows.append(frame_dgli(pos, segs))
    return rows


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("inputs", nargs="+")
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--out", help="save the (frames, 28) features, public pair order")
    a = ap.parse_args()
    files = list_files(a.inputs)
    times, rows = [], []
    for _ in range(a.repeat):
        t = time.perf_counter()
        rows = run(files)
        times.append(time.perf_counter() - t)
    if a.out:
        np.save(a.out, np.array(rows))
    print(json.dumps({"frames": len(rows), "files": len(files), "best_s": min(times),
                      "times_s": times}))


if __name__ == "__main__":
    np.seterr(all="ignore")
    sys.exit(main())
