#!/usr/bin/python3
"""Chart and CSV of bench_cholmod.json: per matrix (one shell's block, the
whole K = 8 path of the finger) the analysis time and the factor's flops per
ordering, and the numeric factorisation's median time with CHOLMOD's OpenMP
regions as compiled and serial.

    /usr/bin/python3 bench/plot_cholmod.py RESULTS_DIR
"""
import csv
import json
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

folder = sys.argv[1] if len(sys.argv) > 1 else "."
result = json.load(open(f"{folder}/bench_cholmod.json"))
rows = result["rows"]
with open(f"{folder}/bench_cholmod.csv", "w", newline="") as out:
    writer = csv.writer(out)
    writer.writerow(["matrix", "rows", "ordering", "analysis_s", "factor_nonzeros", "flops",
                     "factorization_compiled_regions_median_s", "factorization_serial_regions_median_s"])
    for r in rows:
        compiled = r.get("factorization_compiled_regions", {}).get("median_seconds", "")
        serial = r.get("factorization_serial_regions", {}).get("median_seconds", "")
        writer.writerow([r["matrix"], r["rows"], r["ordering"], r["analysis_seconds"], r["factor_nonzeros"],
                         r["flops"], compiled, serial])

matrices = ["shell", "path"]
fig, axes = plt.subplots(2, 2, figsize=(10, 6))
for column, matrix in enumerate(matrices):
    mine = [r for r in rows if r["matrix"] == matrix]
    labels = [r["ordering"].replace(" (", "\n(") for r in mine]
    ax = axes[0][column]
    ax.bar(range(len(mine)), [1e3 * r["analysis_seconds"] for r in mine], color="#4c72b0")
    for i, r in enumerate(mine):
        ax.text(i, 1e3 * r["analysis_seconds"], f"{r['flops']:.3g} flops", ha="center", va="bottom", fontsize=7)
    ax.set_xticks(range(len(mine)), labels, fontsize=7)
    ax.set_ylabel("analysis, ms")
    ax.set_title(f"{matrix} ({mine[0]['rows']} rows): orderings", fontsize=9)
    timed = next(r for r in mine if "factorization_serial_regions" in r)
    ax = axes[1][column]
    settings = [("factorization_compiled_regions", "as compiled\n(4 threads each)"), ("factorization_serial_regions", "serial")]
    ax.bar(range(2), [1e3 * timed[key]["median_seconds"] for key, _ in settings], color=["#dd8452", "#55a868"])
    ax.set_xticks(range(2), [label for _, label in settings], fontsize=8)
    ax.set_ylabel("factorisation (median), ms")
    ax.set_title(f"{matrix}: CHOLMOD's OpenMP regions, {result['threads']} BLAS threads", fontsize=9)
fig.suptitle(result["scene"], fontsize=9)
fig.tight_layout()
fig.savefig(f"{folder}/bench_cholmod.png", dpi=120)
print(f"wrote {folder}/bench_cholmod.csv and {folder}/bench_cholmod.png")
