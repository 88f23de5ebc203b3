#!/usr/bin/python3
"""Speed against accuracy: ‖∇E‖ / ‖∇E₀‖ over wall time for every run of a
benchmark JSON with histories (bench_backends.json, bench_quasi_newton.json),
one panel per scene, the paper's criterion dashed.

    /usr/bin/python3 bench/plot_convergence.py RESULTS.json [OUT.png]
"""
import json
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

source = sys.argv[1]
target = sys.argv[2] if len(sys.argv) > 2 else source.rsplit(".", 1)[0] + ".png"
runs = json.load(open(source))["runs"]
scenes = list(dict.fromkeys(r["scene"] for r in runs))
fig, axes = plt.subplots(1, len(scenes), figsize=(5.5 * len(scenes), 4), squeeze=False)
for ax, scene in zip(axes[0], scenes):
    for r in (r for r in runs if r["scene"] == scene):
        h = r["history"]
        ax.semilogy([p["seconds"] for p in h], [p["gradient_norm"] / r["initial_gradient_norm"] for p in h],
                    marker=".", ms=3, lw=1, label=f"{r['backend']} ({r['iterations']} it, {r['status']})")
        paper = r["paper_gradient_tolerance"] / r["initial_gradient_norm"]
    ax.axhline(paper, color="k", ls="--", lw=0.8)
    ax.text(ax.get_xlim()[1], paper, "paper's criterion", ha="right", va="bottom", fontsize=7)
    ax.set_title(scene, fontsize=9)
    ax.set_xlabel("wall time (s)")
    ax.set_ylabel("‖∇E‖ / ‖∇E₀‖")
    ax.legend(fontsize=7)
fig.tight_layout()
fig.savefig(target, dpi=130)
print(f"wrote {target}")
