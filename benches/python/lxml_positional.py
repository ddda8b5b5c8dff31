#!/usr/bin/env python3
"""Extracts the cloth vertices of positional-layout files with lxml and numpy, the way a
user of the public layout would: parse, root[2][j][11][0][0][i][0] @ x, y, z, one
float32 array (frames, vertices, 3) per file, string-to-float conversion vectorised.

    python3 benches/python/lxml_positional.py FILE... [--repeat N]

Prints JSON: {"frames", "files", "bytes", "best_s", "times_s", "checksum"}. Needs lxml
and numpy (`python3 -m pip install lxml numpy`). Used by `cargo bench --bench xml` as
the same-run, one-core baseline of the positional extract.
"""
import argparse
import json
import os
import time

import numpy as np
from lxml import etree


def extract(path):
    root = etree.parse(path).getroot()
    values = []
    frames = 0
    for frame in root[2]:
        for v in frame[11][0][0]:
            c = v[0]
            values.append(c.get("x"))
            values.append(c.get("y"))
            values.append(c.get("z"))
        frames += 1
    arr = np.array(values).astype(np.float32)
    return arr.reshape(frames, -1, 3)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("files", nargs="+")
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    times = []
    out = []
    for _ in range(a.repeat):
        t = time.perf_counter()
        out = [extract(f) for f in a.files]
        times.append(time.perf_counter() - t)
    print(json.dumps({
        "frames": sum(x.shape[0] for x in out),
        "files": len(out),
        "bytes": sum(os.path.getsize(f) for f in a.files),
        "best_s": min(times),
        "times_s": times,
        "checksum": float(sum(float(np.sum(x, dtype=np.float64)) for x in out)),
    }))


if __name__ == "__main__":
    main()
