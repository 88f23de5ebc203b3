#!/usr/bin/python3
"""Chart of bench_decimation.json: per scene, plain quadrics (weight 0) against
deformation-aware decimation (two levels): how far the prolongated coarse
geodesic, and the prolongated restriction of the fine one, are above the fine
optimum E*, and the fine level's Newton iterations from the prolongated path
(the dashed line: from the linear interpolation).

    /usr/bin/python3 bench/plot_decimation.py RESULTS_DIR
"""
import json
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

folder = sys.argv[1] if len(sys.argv) > 1 else "."
scenes = json.load(open(f"{folder}/bench_decimation.json"))["quality"]
fig, axes = plt.subplots(len(scenes), 2, figsize=(9, 3.2 * len(scenes)), squeeze=False)
for row, scene in zip(axes, scenes):
    runs = scene["runs"]
    labels = [f"w = {r['deformation_weight']:g}" for r in runs]
    x = range(len(runs))
    row[0].bar([i - 0.2 for i in x], [r["relative_gap_to_fine_optimum"] for r in runs], 0.4, label="prolongated coarse geodesic")
    row[0].bar([i + 0.2 for i in x], [r["restricted_optimum_relative_gap"] for r in runs], 0.4, label="prolongated restriction of the fine one")
    row[0].set_xticks(list(x), labels)
    row[0].set_ylabel("(E − E*) / E*")
    row[0].set_title(f"{scene['scene']} (K = {scene['steps']}): energy on the fine level", fontsize=9)
    row[0].legend(fontsize=7)
    row[1].bar(list(x), [r["fine_iterations"] for r in runs], color="#55a868")
    row[1].axhline(scene["fine_from_linear_iterations"], color="k", ls="--", lw=1)
    row[1].set_xticks(list(x), labels)
    row[1].set_ylabel("newton iterations")
    row[1].set_title(f"{scene['scene']}: fine level from the prolongated path", fontsize=9)
fig.tight_layout()
fig.savefig(f"{folder}/bench_decimation.png", dpi=120)
print(f"wrote {folder}/bench_decimation.png")
