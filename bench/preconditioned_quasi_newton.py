#!/usr/bin/python3
"""dfp and lbfgs preconditioned by the projected Hessian (--precondition-every N) against
their plain form (N = 0, H0 = gamma I, the paper's) and newton-cg, in one run:

- the hemisphere snap-through (scenes/hemisphere.toml, --gtol 1e-6), where the plain forms
  end against a fold;
- the finger (scenes/finger.toml, K = 8, eta = 1e-4) to the paper's criterion and to
  --gtol 1e-8 (about 1e-8 of its first gradient norm), lbfgs for N = 1, 5, 10, 20, 50.

Every solve: --threads 2, one at a time, capped at --max-time seconds (plain dfp on the
finger does not reach the paper's criterion in 30 minutes: it shows the cap).

  /usr/bin/python3 bench/preconditioned_quasi_newton.py BUILD OUT [--max-time 300]

Writes OUT/preconditioned_quasi_newton.{json,csv,png}; used in docs/backends.md
("dfp and lbfgs with a preconditioner").
"""
import argparse
import csv
import datetime
import json
import os
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
HEMISPHERE = (os.path.join(ROOT, "scenes", "hemisphere.toml"), ["--gtol", "1e-6"])
FINGER_PAPER = (os.path.join(ROOT, "scenes", "finger.toml"), ["--gtol", "-1"])
FINGER_TIGHT = (os.path.join(ROOT, "scenes", "finger.toml"), ["--gtol", "1e-8"])
RUNS = ([("hemisphere", HEMISPHERE, b, n) for b in ("dfp", "lbfgs") for n in (0, 10)] +
        [("hemisphere", HEMISPHERE, "newton-cg", 0)] +
        [("finger, paper's criterion", FINGER_PAPER, "lbfgs", n) for n in (0, 1, 5, 10, 20, 50)] +
        [("finger, paper's criterion", FINGER_PAPER, "dfp", n) for n in (0, 10)] +
        [("finger, gtol 1e-8", FINGER_TIGHT, "lbfgs", n) for n in (1, 5, 10, 20, 50)] +
        [("finger, gtol 1e-8", FINGER_TIGHT, "dfp", 10)] +
        [("finger, gtol 1e-8", FINGER_TIGHT, "newton-cg", 0)])


def solve(exe, scene, extra, backend, every, max_time):
    with tempfile.TemporaryDirectory() as out:
        command = [exe, "solve", scene, "--backend", backend, "--threads", "2", "--quiet", "--max-iter", "100000",
                   "--max-time", str(max_time), "--out", out] + extra
        if every:
            command += ["--precondition-every", str(every)]
        result = subprocess.run(command, capture_output=True, text=True)
        path = os.path.join(out, "report.json")
        if not os.path.exists(path):
            sys.exit("preconditioned_quasi_newton.py: %s: %s" % (" ".join(command), result.stderr.strip()))
        r = json.load(open(path))
    row = {key: r[key] for key in ["status", "iterations", "path_energy", "gradient_norm", "gradient_tolerance",
                                   "hessian_evaluations", "factorizations", "wall_seconds"]}
    row["second_order_check_seconds"] = r["timings"].get("second_order_check", 0.0)
    row["command"] = " ".join(["shellnewton"] + command[1:2] + [os.path.relpath(scene, ROOT)] + command[3:]
                              ).replace(out, "OUT")
    return row


def chart(rows, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    for case, marker in (("finger, paper's criterion", "o"), ("finger, gtol 1e-8", "s")):
        chosen = [r for r in rows if r["case"] == case and r["backend"] == "lbfgs" and r["precondition_every"] > 0]
        every = [r["precondition_every"] for r in chosen]
        axes[0].plot(every, [r["iterations"] for r in chosen], marker=marker, label=case)
        axes[1].plot(every, [r["wall_seconds"] for r in chosen], marker=marker, label=case)
        reference = [r for r in rows if r["case"] == case and
                     (r["backend"] == "newton-cg" or (r["backend"] == "lbfgs" and r["precondition_every"] == 0))]
        for r in reference:
            axes[1].axhline(r["wall_seconds"], ls="--", lw=0.8, color="gray")
            axes[1].annotate("%s%s, %s" % (r["backend"], " plain" if r["backend"] == "lbfgs" else "", case),
                             (every[-1], r["wall_seconds"]), fontsize=6, ha="right", va="bottom")
    for ax, label in zip(axes, ("iterations", "wall time [s]")):
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("preconditioner rebuilt every N iterations")
        ax.set_ylabel(label)
        ax.legend(fontsize=7)
    fig.suptitle("lbfgs preconditioned by the projected Hessian, finger (K = 8, 2 threads)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=130)


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("build")
    parser.add_argument("out")
    parser.add_argument("--max-time", type=float, default=300)
    args = parser.parse_args()
    exe = os.path.join(os.path.abspath(args.build), "shellnewton")
    os.makedirs(args.out, exist_ok=True)
    began, load = datetime.datetime.now(), os.getloadavg()[0]
    rows = []
    for case, (scene, extra), backend, every in RUNS:
        row = dict(case=case, backend=backend, precondition_every=every, **solve(exe, scene, extra, backend, every,
                                                                                  args.max_time))
        rows.append(row)
        print("%-26s %-9s N = %2d: %-18s %6d it. %8.2f s  E = %.10g  |grad E| = %.2e" % (
            case, backend, every, row["status"], row["iterations"], row["wall_seconds"], row["path_energy"],
            row["gradient_norm"]), flush=True)
    commit = subprocess.run(["git", "-C", ROOT, "rev-parse", "--short", "HEAD"], capture_output=True,
                            text=True).stdout.strip()
    stamp = {"commit": commit, "date": began.isoformat(timespec="seconds"),
             "load_at_start": load, "max_time": args.max_time,
             "command": "bench/preconditioned_quasi_newton.py " + " ".join(sys.argv[1:]),
             "seconds": (datetime.datetime.now() - began).total_seconds()}
    base = os.path.join(args.out, "preconditioned_quasi_newton")
    with open(base + ".json", "w") as f:
        json.dump({"stamp": stamp, "runs": rows}, f, indent=1)
    with open(base + ".csv", "w", newline="") as f:
        writer = csv.DictWriter(f, list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    chart(rows, base + ".png")
    print("%d solves in %.0f s; wrote %s.{json,csv,png}" % (len(rows), stamp["seconds"], base))


if __name__ == "__main__":
    main()
