#!/usr/bin/python3
"""Peak memory and time against unknowns from bench_scale's results (JSON),
one series per file and backend (the file's name in the legend: e.g. the
runs with and without the end point's check).

    /usr/bin/python3 bench/plot_scale.py bench/results/bench_scale.json bench/results/bench_scale_estimate.json \
        bench/results/bench_scale_no_check.json -o bench/results/bench_scale.png
"""
import argparse
import json
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt


def plot_series(memory, time, name, backend, marker, runs):
    """One backend's cases of one result file, against unknowns."""
    mine = sorted((r for r in runs if r["backend"] == backend), key=lambda r: r["unknowns"])
    if not mine:
        return
    n = [r["unknowns"] for r in mine]
    methods = sorted({r.get("second_order_method") or "?" for r in mine if r.get("second_order_checked")})
    label = f"{backend}, {'check by ' + '/'.join(methods) if methods else 'no check'} ({name})"
    memory.loglog(n, [r["peak_rss_bytes"] / 1e9 for r in mine], marker=marker, label=label)
    time.loglog(n, [r["wall_seconds"] for r in mine], marker=marker, label=label + " wall")
    for r in mine:
        memory.annotate(f"L{r['level']} K{r['steps']}", (r["unknowns"], r["peak_rss_bytes"] / 1e9), fontsize=7)


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("results", nargs="+")
    parser.add_argument("-o", "--output", default="bench/results/bench_scale.png")
    args = parser.parse_args()
    fig, (memory, time) = plt.subplots(1, 2, figsize=(12, 4.6))
    for path in args.results:
        name = os.path.splitext(os.path.basename(path))[0]
        runs = [r for r in json.load(open(path)) if r.get("unknowns", -1) > 0]
        for backend, marker in (("newton-cg", "o"), ("newton", "s")):
            plot_series(memory, time, name, backend, marker, runs)
    memory.set_xlabel("unknowns 3 n (K - 1)")
    memory.set_ylabel("peak resident memory [GB]")
    memory.set_title("icosphere r = 2 -> 1, eta = 1e-4, to |grad E| <= 1e-9")
    time.set_xlabel("unknowns 3 n (K - 1)")
    time.set_ylabel("wall seconds (2 threads)")
    for axis in (memory, time):
        axis.grid(True, which="both", alpha=0.3)
        axis.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(args.output, dpi=120)
    print("wrote", args.output)


if __name__ == "__main__":
    main()
