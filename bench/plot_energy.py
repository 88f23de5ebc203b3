#!/usr/bin/python3
"""Chart of bench_energy.json: time of E, grad E and the Hessian assembly
(exact, and projected where the run timed it) on the finger (K = 8), per
thread count, against the speed targets on 2 threads (grad E 20 ms, Hessian
100 ms).

    /usr/bin/python3 bench/plot_energy.py RESULTS_DIR
"""
import json
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

folder = sys.argv[1] if len(sys.argv) > 1 else "."
rows = json.load(open(f"{folder}/bench_energy.json"))
panels = [
    ("energy_seconds", "E", None),
    ("gradient_seconds", "∇E", 0.020),
    ("hessian_seconds", "Hessian", 0.100),
    ("projected_hessian_seconds", "projected Hessian", None),
]
panels = [p for p in panels if all(p[0] in r for r in rows)]  # runs before the projected Hessian was timed lack it
fig, axes = plt.subplots(1, len(panels), figsize=(3.5 * len(panels), 3.6))
for ax, (key, title, target) in zip(axes, panels):
    labels = [f"{r['scene']}\n{r['threads']} thr" for r in rows]
    ax.bar(range(len(rows)), [1e3 * r[key] for r in rows], color=["#4c72b0" if r["threads"] == 1 else "#dd8452" for r in rows])
    ax.set_xticks(range(len(rows)), labels, fontsize=7)
    ax.set_title(f"{title} (finger, K = 8, η = 1e-4)", fontsize=9)
    ax.set_ylabel("ms")
    if target:
        ax.axhline(1e3 * target, color="k", ls="--", lw=1)
        ax.text(len(rows) - 0.5, 1e3 * target, "target (2 threads)", ha="right", va="bottom", fontsize=7)
fig.tight_layout()
fig.savefig(f"{folder}/bench_energy.png", dpi=120)
print(f"wrote {folder}/bench_energy.png")
