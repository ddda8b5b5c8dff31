#!/usr/bin/env python3
"""A best-effort Python dGLI pipeline for timing: lxml parse, all vertex attributes of a
file fetched by one XPath, and the 28 coordinates of all frames in one vectorised
numpy pass (the robust atan2 fan of the spec's section 1.3, forward difference eps = 1e-5).

    python3 benches/python/best_effort.py DIR_OR_FILES... [--repeat N] [--out FILE.npy]

Prints JSON: {"frames", "files", "best_s", "times_s"}. Needs numpy and lxml
(`python3 -m pip install numpy lxml`). Used by `cargo bench --bench dgli`. `--out` saves
the (frames, 28) features in the spec's pair order, to check them against clothtool.
"""
import argparse
import json
import os
import sys
import time

import numpy as np
from lxml import etree

EPS = 1e-5
DBL_EPSILON = np.finfo(np.float64).eps
VERTEX_ATTRIBUTES = etree.XPath("frames/frame/cloth/mesh/vertices/v/p/@*", smart_strings=False)
PAIRS = [(i, j) for i in range(1, 8) for j in range(i)]  # (1,0), (2,0), (2,1), ...


def load_positions(path):
    """(frames, particles, 3) float64 and the grid side, from a clothtool v1 XML file."""
    root = etree.parse(path).getroot()
    cloth = root.find("header/cloth")
    rows, cols = int(cloth.get("rows")), int(cloth.get("cols"))
    # Every <p x y z> attribute in document order, as plain strings (lxml's default "smart"
    # strings cost 50% more); measured the fastest of xpath per axis, findall + get and
    # iterparse on this file layout.
    values = VERTEX_ATTRIBUTES(root)
    pos = np.array(list(map(float, values))).reshape(-1, rows * cols, 3)
    return pos, rows, cols


def segments(rows, cols, offset=1):
    """The 8 corner segments of a rows x cols grid, (8, 2) particle indices."""
    p = lambda r, c: r * cols + c
    border = [p(0, c) for c in range(cols - 1)]
    border += [p(r, cols - 1) for r in range(rows - 1)]
    border += [p(rows - 1, c) for c in range(cols - 1, 0, -1)]
    border += [p(r, 0) for r in range(rows - 1, 0, -1)]
    corners = [0, cols - 1, cols - 1 + rows - 1, 2 * (cols - 1) + rows - 1]
    n = len(border)
    out = []
    for k in range(4):
        q = corners[k]
        nxt = q + (corners[(k + 1) % 4] + n - q) % n
        out.append((border[(q + offset) % n], border[(q + offset + 1) % n]))
        out.append((border[(nxt - 1 - offset) % n], border[(nxt - offset) % n]))
    return np.array(out)


def norm(v):
    return np.sqrt(np.einsum("...k,...k->...", v, v))


def dot(u, v):
    return np.einsum("...k,...k->...", u, v)


def omega(a, b, c, d):
    """Signed solid angle, vectorised over leading axes (spec 1.3, rules 1-4)."""
    r13, r14, r24, r23 = c - a, d - a, d - b, c - b
    r12, r34 = b - a, d - c
    n13, n14, n24, n23 = norm(r13), norm(r14), norm(r24), norm(r23)
    l1, l2 = norm(r12), norm(r34)
    big_r = np.maximum(np.maximum(n13, n14), np.maximum(n24, n23))
    tau = 1e-12 * np.maximum(np.maximum(l1, l2), big_r)
    small = np.minimum(np.minimum(n13, n14), np.minimum(n24, n23))
    triple = dot(np.cross(r34, r12), r13)
    zero = ((l1 <= tau) | (l2 <= tau) | (small <= tau)
            | (np.abs(triple) <= 8 * DBL_EPSILON * l1 * l2 * big_r))
    num1 = dot(r13, np.cross(r14, r24))
    den1 = n13 * n14 * n24 + dot(r13, r14) * n24 + dot(r13, r24) * n14 + dot(r14, r24) * n13
    num2 = dot(r13, np.cross(r24, r23))
    den2 = n13 * n24 * n23 + dot(r13, r24) * n23 + dot(r13, r23) * n24 + dot(r24, r23) * n13
    w = -2.0 * (np.arctan2(num1, den1) + np.arctan2(num2, den2))
    return np.where(zero, 0.0, w)


def features(pos, segs, eps=EPS):
    """(frames, 28) forward-difference dGLI of every frame at once."""
    ends = pos[:, segs]  # (F, 8, 2, 3)
    i = np.array([p[0] for p in PAIRS])
    j = np.array([p[1] for p in PAIRS])
    a, b = ends[:, i, 0], ends[:, i, 1]
    c, d = ends[:, j, 0], ends[:, j, 1]
    lift = np.array([0.0, 0.0, eps])
    return (omega(a, b + lift, c, d + lift) - omega(a, b, c, d)) / eps


def list_files(inputs):
    files = []
    for p in inputs:
        if os.path.isdir(p):
            files += [os.path.join(p, f) for f in sorted(os.listdir(p)) if f.endswith(".xml")]
        else:
            files.append(p)
    return files


def run(files):
    out = []
    for path in files:
        pos, rows, cols = load_positions(path)
        out.append(features(pos, segments(rows, cols)))
    return np.concatenate(out)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("inputs", nargs="+")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--out")
    a = ap.parse_args()
    files = list_files(a.inputs)
    times, table = [], None
    for _ in range(a.repeat):
        t = time.perf_counter()
        table = run(files)
        times.append(time.perf_counter() - t)
    if a.out:
        np.save(a.out, table)
    print(json.dumps({"frames": int(table.shape[0]), "files": len(files), "best_s": min(times),
                      "times_s": times}))


if __name__ == "__main__":
    np.seterr(all="ignore")
    sys.exit(main())
