#!/usr/bin/python3
"""Peak memory and time against unknowns from bench_scale's results (JSON).

    /usr/bin/python3 bench/plot_scale.py bench/results/bench_scale*.json -o bench/results/bench_scale.png
"""
import argparse
import json

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("results", nargs="+")
    parser.add_argument("-o", "--output", default="bench/results/bench_scale.png")
    args = parser.parse_args()
    runs = [r for path in args.results for r in json.load(open(path)) if "unknowns" in r]
    fig, (memory, time) = plt.subplots(1, 2, figsize=(11, 4.2))
    for backend, marker in (("newton-cg", "o"), ("newton", "s")):
        mine = sorted((r for r in runs if r["backend"] == backend), key=lambda r: r["unknowns"])
        if not mine:
            continue
        n = [r["unknowns"] for r in mine]
        memory.loglog(n, [r["peak_rss_bytes"] / 1e9 for r in mine], marker=marker, label=backend)
        time.loglog(n, [r["wall_seconds"] for r in mine], marker=marker, label=backend + " wall")
        time.loglog(n, [r["cpu_seconds"] for r in mine], marker=marker, linestyle="--", label=backend + " processor")
        for r in mine:
            memory.annotate(f"L{r['level']} K{r['steps']}", (r["unknowns"], r["peak_rss_bytes"] / 1e9), fontsize=7)
    memory.set_xlabel("unknowns 3 n (K - 1)")
    memory.set_ylabel("peak resident memory [GB]")
    memory.set_title("icosphere r = 2 -> 1, eta = 1e-4, to |grad E| <= 1e-9")
    time.set_xlabel("unknowns 3 n (K - 1)")
    time.set_ylabel("seconds (shared 2-core machine)")
    for axis in (memory, time):
        axis.grid(True, which="both", alpha=0.3)
        axis.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(args.output, dpi=120)
    print("wrote", args.output)


if __name__ == "__main__":
    main()
