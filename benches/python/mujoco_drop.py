#!/usr/bin/env python3
"""MuJoCo flex-cloth version of the cloth-sim `drop` bench scene, for a side-by-side ratio.

Scene: a 0.5 m square cloth, 20 x 20 particles, 0.1 kg, held flat 0.3 m above a plane and
released at t = 0; 600 frames at 60 Hz (10 s simulated), one CPU thread.

MuJoCo steps with its own timestep (default 2 ms here, `--timestep` to change; it needs a
small one for a stiff cloth), so one 60 Hz frame is `round(1/60 / timestep)` mj_step calls.
Prints one JSON object: frames/s, real-time factor, and the settings.

    python3 -m venv /tmp/venv-mj && /tmp/venv-mj/bin/pip install mujoco
    /tmp/venv-mj/bin/python benches/python/mujoco_drop.py [--timestep 0.002] [--selfcollide]
"""

import argparse
import json
import time

import mujoco

MJCF = """
<mujoco model="drop">
  <option timestep="{timestep}" integrator="implicitfast" solver="CG" tolerance="1e-6"/>
  <size memory="64M"/>
  <worldbody>
    <geom name="floor" type="plane" size="2 2 0.1" friction="0.6 0.005 0.0001"/>
    <flexcomp name="cloth" type="grid" dim="2" count="20 20 1"
              spacing="{spacing} {spacing} {spacing}" pos="0 0 0.3" radius="0.0015"
              mass="0.1">
      <edge equality="true" damping="0.001"/>
      <contact selfcollide="{selfcollide}" condim="3" solref="0.003 1"/>
    </flexcomp>
  </worldbody>
</mujoco>
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--timestep", type=float, default=0.002)
    ap.add_argument("--frames", type=int, default=600)
    ap.add_argument("--selfcollide", action="store_true", help="flex self-collision (bvh)")
    args = ap.parse_args()

    xml = MJCF.format(
        timestep=args.timestep,
        spacing=0.5 / 19,
        selfcollide="bvh" if args.selfcollide else "none",
    )
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    steps_per_frame = max(1, round((1.0 / 60.0) / model.opt.timestep))

    t0 = time.perf_counter()
    for _ in range(args.frames):
        for _ in range(steps_per_frame):
            mujoco.mj_step(model, data)
    elapsed = time.perf_counter() - t0

    z = data.flexvert_xpos[:, 2]
    fps = args.frames / elapsed
    print(
        json.dumps(
            {
                "engine": "mujoco",
                "version": mujoco.__version__,
                "scene": "drop 0.5 m 20x20 0.1 kg from 0.3 m",
                "frames": args.frames,
                "timestep_s": model.opt.timestep,
                "steps_per_frame": steps_per_frame,
                "selfcollide": args.selfcollide,
                "elapsed_s": round(elapsed, 4),
                "frames_per_s": round(fps, 2),
                "real_time_factor": round(fps / 60.0, 3),
                "final_min_z_m": float(z.min()),
                "final_max_z_m": float(z.max()),
            }
        )
    )


if __name__ == "__main__":
    main()
