#!/usr/bin/env python3
"""Times clothtool.rerun.save on one recording against a per-frame rr.log baseline.

    python benches/python/rerun_log.py REC [--repeat N]

Each variant writes an .rrd file to a temporary folder (what `python -m clothtool.rerun REC
--save out.rrd` does); best of N wall-clock runs, all in this one process, so the ratio is
measured in the same run:

- `read`: `clothtool.read(REC)` alone (part of every other figure);
- `columns`: `clothtool.rerun.save(REC, out)`: read, then every entity through
  `send_columns` in batches of 256 frames;
- `columns_dgli`: the same with `dgli=True` (adds `clothtool.dgli` of every frame);
- `per_frame`: the baseline: the same entities and values (mesh positions, normals and
  colours, controller transforms, triggers, grasp points, holders) with one `rr.log` call
  per entity per frame after `rr.set_time`, the row-oriented way.

Prints JSON with the frame count, the best time of each variant and per_frame / columns.
"""

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np
import rerun as rr

import clothtool
import clothtool.rerun as ctr


def per_frame(path, out):
    """The row-oriented baseline: one rr.log per entity per frame."""
    rec = clothtool.read(path)
    stream = rr.RecordingStream(ctr.APPLICATION_ID, recording_id="per_frame")
    stream.save(out)
    rr.log(
        "world/cloth",
        rr.Mesh3D.from_fields(triangle_indices=rec.triangles),
        static=True,
        recording=stream,
    )
    holders = ctr._particle_holders(rec.header, rec.particle_count)
    for k in range(len(rec)):
        stream.set_time("time", duration=np.timedelta64(int(rec.t_ns[k]), "ns"))
        stream.set_time("frame", sequence=int(rec.index[k]))
        grasped = rec.grasped[k].astype(np.int64)
        colors = np.full(rec.particle_count, ctr._CLOTH, dtype=np.uint32)
        for g, ids in enumerate(holders):
            if grasped[g] > 0:
                colors[ids] = ctr._HOLDER_COLORS[grasped[g]]
        normals = ctr.vertex_normals(rec.positions[k : k + 1], rec.triangles)[0]
        rr.log(
            "world/cloth",
            rr.Mesh3D.from_fields(
                vertex_positions=rec.positions[k], vertex_normals=normals, vertex_colors=colors
            ),
            recording=stream,
        )
        for c, name in enumerate(("left", "right")):
            rr.log(
                f"world/controllers/{name}",
                rr.Transform3D(
                    translation=rec.controller_positions[k, c],
                    quaternion=rr.Quaternion(xyzw=rec.controller_orientations[k, c]),
                ),
                recording=stream,
            )
        rr.log("controllers/trigger", rr.Scalars(rec.triggers[k]), recording=stream)
        rr.log(
            "world/grasp_points",
            rr.Points3D(rec.grasp_positions[k], colors=ctr._HOLDER_COLORS[grasped]),
            recording=stream,
        )
        rr.log("grasp/holder", rr.Scalars(grasped.astype(np.float64)), recording=stream)
        rr.log("grasp/any_held", rr.Scalars(float(grasped.any())), recording=stream)
    stream.flush()
    stream.disconnect()


def best(fn, repeat):
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times), times


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("recording")
    ap.add_argument("--repeat", type=int, default=5)
    a = ap.parse_args()
    frames = len(clothtool.read(a.recording))
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "out.rrd"
        variants = {
            "read": lambda: clothtool.read(a.recording),
            "columns": lambda: ctr.save(a.recording, out),
            "columns_dgli": lambda: ctr.save(a.recording, out, dgli=True),
            "per_frame": lambda: per_frame(a.recording, out),
        }
        result = {"frames": frames, "repeat": a.repeat}
        for name, fn in variants.items():
            result[f"{name}_best_s"], result[f"{name}_times_s"] = best(fn, a.repeat)
        result["rrd_bytes"] = None
        ctr.save(a.recording, out)
        result["rrd_bytes"] = out.stat().st_size
    result["ratio_per_frame_over_columns"] = result["per_frame_best_s"] / result["columns_best_s"]
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
