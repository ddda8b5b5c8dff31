"""Plot the dGLI coordinates of a recording over time and save a PNG.

    python examples/plot_dgli.py RECORDING.xml [-o dgli.png]

Without a recording it simulates the built-in corner fold first. Notebook-style: each
block below can be pasted into a cell.
"""

import argparse
import pathlib

import matplotlib

matplotlib.use("Agg")  # files only, no display needed
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import clothtool  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("recording", nargs="?", help=".xml or .mcap recording")
    parser.add_argument("-o", "--out", default="dgli.png", help="PNG to write")
    args = parser.parse_args()

    # 1. Load a recording: arrays with the frame axis first.
    if args.recording:
        rec = clothtool.read(args.recording)
        title = pathlib.Path(args.recording).name
    else:
        rec = clothtool.simulate("corner_fold")
        title = "simulated corner fold"
    print(rec, "positions", rec.positions.shape, rec.positions.dtype)

    # 2. The 28 dGLI coordinates of every frame: (F, 28) float64.
    values = clothtool.dgli(rec.positions, grid=rec.grid)
    pairs = clothtool.pairs()

    # 3. Plot them over time, shading the frames where the cloth is held.
    fig, (ax, ax_grasp) = plt.subplots(
        2, 1, figsize=(10, 6), sharex=True, gridspec_kw={"height_ratios": [5, 1]}
    )
    for k, (i, j) in enumerate(pairs):
        ax.plot(rec.times, values[:, k], lw=1, label=f"({i},{j})")
    held = (rec.grasped != 0).any(axis=1)
    for a in (ax, ax_grasp):
        a.fill_between(rec.times, 0, 1, where=held, transform=a.get_xaxis_transform(),
                       color="0.9", step="mid")
    ax.set_ylabel("dGLI (1/m)")
    ax.set_title(f"dGLI coordinates: {title}")
    ax.legend(ncol=7, fontsize=6, loc="upper left")
    ax_grasp.step(rec.times, held.astype(int), where="mid", color="k")
    ax_grasp.set_yticks([0, 1], ["free", "held"])
    ax_grasp.set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(args.out, dpi=100)
    print(f"wrote {args.out}: {values.shape[0]} frames, max |dGLI| "
          f"{np.nanmax(np.abs(values)):.2f} 1/m")


if __name__ == "__main__":
    main()
