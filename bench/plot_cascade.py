#!/usr/bin/python3
"""Chart of bench_cascade's results: wall time per backend and number of
levels for each scene, each bar split into its levels' seconds (coarsest at
the bottom), unconverged runs hatched.

    /usr/bin/python3 bench/plot_cascade.py bench/results/bench_cascade.json [more.json ...]

Writes a PNG beside the first file (same name, .png)."""

import json
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main(paths):
    runs = []
    for path in paths:
        with open(path) as f:
            runs += json.load(f)["runs"]
    scenes = sorted({r["scene"] for r in runs})
    fig, axes = plt.subplots(len(scenes), 1, figsize=(11, 4 * len(scenes)), squeeze=False)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for axis, scene in zip(axes[:, 0], scenes):
        mine = [r for r in runs if r["scene"] == scene]
        labels = []
        for i, r in enumerate(mine):
            bottom = 0.0
            for level, entry in enumerate(r["per_level"]):
                axis.bar(i, entry["seconds"], bottom=bottom, color=colours[level % len(colours)],
                         hatch=None if r["status"] == "converged" else "//", edgecolor="black", linewidth=0.5,
                         label=f"level {level + 1}")
                bottom += entry["seconds"]
            axis.text(i, r["wall_seconds"], f"{r['wall_seconds']:.2f}", ha="center", va="bottom", fontsize=7)
            labels.append(f"{r['backend']}\nL={r['levels_asked']}" + (f" ({r['levels']})" if r["levels_asked"] == "auto" else ""))
        axis.set_xticks(range(len(mine)))
        axis.set_xticklabels(labels, fontsize=7)
        axis.set_ylabel("wall time [s]")
        axis.set_yscale("log")
        axis.set_title(f"{scene}: cascade wall time by level (hatched: not converged)")
        # One legend entry per level, in order (every bar labels its levels).
        handles = dict(zip(*reversed(axis.get_legend_handles_labels())))
        names = sorted(handles)
        axis.legend([handles[n] for n in names], names, fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    fig.tight_layout()
    out = paths[0].rsplit(".", 1)[0] + ".png"
    fig.savefig(out, dpi=120)
    print("wrote", out)


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    main(sys.argv[1:])
