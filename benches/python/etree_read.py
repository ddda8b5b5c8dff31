#!/usr/bin/env python3
"""Reads a recording the way the public CloSE loader does: ElementTree, positional access.

    python3 benches/python/etree_read.py FILE [--repeat N]

Prints JSON: {"frames", "particles", "best_s", "times_s"}. Used by `cargo bench --bench
xml` as the same-run baseline, and by the tests to check positional compatibility.
"""
import argparse
import json
import time
import xml.etree.ElementTree as ET


def load_positions(path):
    """All frames' vertex positions as nested lists, root[2][j][11][0][0][i][0]@x,y,z."""
    root = ET.parse(path).getroot()
    frames = []
    for frame in root[2]:
        verts = frame[11][0][0]
        frames.append([
            (float(v[0].attrib["x"]), float(v[0].attrib["y"]), float(v[0].attrib["z"]))
            for v in verts
        ])
    return frames


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("file")
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    times = []
    frames = []
    for _ in range(a.repeat):
        t = time.perf_counter()
        frames = load_positions(a.file)
        times.append(time.perf_counter() - t)
    print(json.dumps({
        "frames": len(frames),
        "particles": len(frames[0]) if frames else 0,
        "best_s": min(times),
        "times_s": times,
    }))


if __name__ == "__main__":
    main()
