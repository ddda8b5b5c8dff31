"""Regenerates legacy_parallel.json: exactly parallel 3D segment pairs (D - C = B - A) and
the public code's legacy dGLI of each, evaluated with numpy in the public code's operation
order (lift B and D by eps, difference of the double lift, arcsin form, -10 for NaN).

Run: python3 legacy_parallel.py > legacy_parallel.json
"""
import json

import numpy as np

EPS = 1e-5


def lift(p, e):
    p = np.array(p, float).copy()
    p[2] += e
    return p


def omega(p1, p2, p3, p4):
    r13, r14, r23, r24 = p3 - p1, p4 - p1, p3 - p2, p4 - p2
    r12, r34 = p2 - p1, p4 - p3
    n = [np.cross(r13, r14), np.cross(r14, r24), np.cross(r24, r23), np.cross(r23, r13)]
    n = [x / np.linalg.norm(x) for x in n]
    s = sum(np.arcsin(np.dot(n[i], n[(i + 1) % 4])) for i in range(4))
    return np.sign(np.dot(np.cross(r34, r12), r13)) * s


def legacy(a, b, c, d):
    b1, d1 = lift(b, EPS), lift(d, EPS)
    with np.errstate(invalid="ignore"):
        r = (omega(a, lift(b1, EPS), c, lift(d1, EPS)) - omega(a, b1, c, d1)) / EPS
    return -10.0 if np.isnan(r) else float(r)


rng = np.random.default_rng(1)
vectors = []
for k in range(400):
    a, u, c = rng.uniform(-0.5, 0.5, 3), rng.uniform(-0.5, 0.5, 3), rng.uniform(-0.5, 0.5, 3)
    b = a + u
    d = c + (b - a)
    if np.any(np.cross(b - a, d - c) != 0) or len(vectors) >= 80:
        continue
    vectors.append({
        "id": f"parallel_{k}",
        "kind": "segment_pair",
        "input": {"A": list(a), "B": list(b), "C": list(c), "D": list(d)},
        "expected": {"dgli_public_compat": legacy(a, b, c, d)},
        "tolerance": {"dgli": {"atol": 1e-9, "rtol": 0.0}},
    })
print(json.dumps({"format": "clothtool-dgli-vectors/1", "vectors": vectors}, indent=1))
