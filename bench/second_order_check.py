#!/usr/bin/python3
"""What the second-order check at the end of a solve costs: the finger (32 739
unknowns, K = 8, base fixed) solved with newton and newton-cg, each with the
check by inertia (its Hessian assembly, CHOLMOD analysis and factorisation
of the gauged Hessian) and by estimate (Lanczos preconditioned by the shell
blocks' factors), each run `--repeat` times, the runs of one repeat one
after the other; the check's wall time against the whole solve, from
report.json (timings.second_order_check, timings.total). Medians.

    /usr/bin/python3 bench/second_order_check.py [BUILD_DIR] [--repeat N] [--threads T]

Writes bench/results/second_order_check.json and .csv.
"""
import argparse
import json
import pathlib
import statistics
import subprocess
import tempfile

root = pathlib.Path(__file__).resolve().parent.parent
parser = argparse.ArgumentParser()
parser.add_argument("build", nargs="?", default=str(root / "build"))
parser.add_argument("--repeat", type=int, default=3)
parser.add_argument("--threads", type=int, default=2)
args = parser.parse_args()
cli = pathlib.Path(args.build) / "shellnewton"

cases = [(backend, method) for backend in ["newton", "newton-cg"] for method in ["inertia", "estimate"]]
runs = []
for repeat in range(args.repeat):
    for backend, method in cases:
        with tempfile.TemporaryDirectory() as out:
            subprocess.run([str(cli), str(root / "scenes/finger.toml"), "--backend", backend, "--threads",
                            str(args.threads), "--second-order-method", method, "--out", out, "--quiet"],
                           check=True)
            report = json.load(open(pathlib.Path(out) / "report.json"))
        runs.append({"backend": backend, "method": method, "repeat": repeat, "status": report["status"],
                     "unknowns": report["unknowns"], "iterations": report["iterations"],
                     "negative_eigenvalues": report["negative_eigenvalues"],
                     "check_seconds": report["timings"]["second_order_check"],
                     "solve_seconds": report["timings"]["total"], "message": report["message"]})
        print({k: v for k, v in runs[-1].items() if k != "message"}, flush=True)

summary = []
for backend, method in cases:
    mine = [r for r in runs if r["backend"] == backend and r["method"] == method]
    check = statistics.median(r["check_seconds"] for r in mine)
    total = statistics.median(r["solve_seconds"] for r in mine)
    summary.append({"backend": backend, "method": method, "runs": len(mine), "unknowns": mine[0]["unknowns"],
                    "statuses": sorted({r["status"] for r in mine}), "median_check_seconds": check,
                    "median_solve_seconds": total, "check_fraction": check / total})
    print(f"{backend}, {method}: check {check:.3f} s of {total:.3f} s ({100 * check / total:.1f} %)")

results = root / "bench/results"
json.dump({"threads": args.threads, "runs": runs, "summary": summary},
          open(results / "second_order_check.json", "w"), indent=2)
with open(results / "second_order_check.csv", "w") as f:
    f.write("backend,method,runs,unknowns,median_check_seconds,median_solve_seconds,check_fraction\n")
    for s in summary:
        f.write(f"{s['backend']},{s['method']},{s['runs']},{s['unknowns']},{s['median_check_seconds']:.4f},"
                f"{s['median_solve_seconds']:.4f},{s['check_fraction']:.4f}\n")
