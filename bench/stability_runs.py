#!/usr/bin/python3
"""Stability runs: one `shellnewton solve` per scene and backend, the report.json of each
kept under OUT/<scene>_<backend>.json and a summary CSV (backend, status, iterations, E,
|grad E|, second_order_checked, negative_eigenvalues, saddle escapes, min |n + n'| over the interior edges
of all K + 1 shells of the end path (scripts/fold_measure.py; the fixed start and end shells
included: on the finger the end shell's own crease, 0.795, is that minimum), wall time [shared
machine]). Used for docs/stability.md ("Snap-through", "Stiff bending").

  /usr/bin/python3 bench/stability_runs.py BUILD OUT --set hemisphere [--tag before]
  /usr/bin/python3 bench/stability_runs.py BUILD OUT --set finger-eta --max-time 600
  /usr/bin/python3 bench/stability_runs.py BUILD OUT --set finger-continuation --max-time 240 --jobs 2
  /usr/bin/python3 bench/stability_runs.py BUILD OUT --set plate-cascade --jobs 2
  (--backends and --names pick a subset of a set's backends and runs)

finger-continuation: the finger at eta = 1 (direct), 10 and 100 from the linear interpolation ("direct") and
with --eta-from 1 (continuation in eta), to --gtol 1e-7 eta (above the round-off floor of grad E,
which grows with E); kinsol only with continuation (with its former exact Jacobian it failed
direct at its first iteration; the finger-eta set runs it direct).

plate-cascade: the plate rolled up (no fixed vertices, K = 8, --gtol 1e-5) on one level and as a
three-level cascade (98, 327 and 1 089 vertices, K = 2, 4, 8); the CSV's per_level column gives
each level's vertices, status and E (docs/folds.md, "Steps that flip a face").
"""
import concurrent.futures
import argparse
import csv
import json
import os
import re
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ALL = ["newton", "newton-cg", "ipopt", "kinsol", "dfp", "lbfgs"]
SECOND_ORDER = ["newton", "newton-cg", "ipopt", "kinsol"]


def runs(which):
    """(name, scene, extra arguments, backends) of a set."""
    if which == "hemisphere":
        return [("hemisphere", "scenes/hemisphere.toml", ["--gtol", "1e-6"], ALL)]
    if which == "finger-eta":
        return [("finger_eta%s" % eta, "scenes/finger.toml", ["--eta", eta, "--gtol", "1e-7"], SECOND_ORDER)
                for eta in ["1", "10", "100"]]
    if which == "finger-continuation":
        sets = [("finger_eta1_direct", "scenes/finger.toml", ["--eta", "1", "--gtol", "1e-7"], SECOND_ORDER[:3])]
        for eta in ["10", "100"]:
            common = ["--eta", eta, "--gtol", "%g" % (1e-7 * float(eta))]
            sets.append(("finger_eta%s_direct" % eta, "scenes/finger.toml", common, SECOND_ORDER[:3]))
            sets.append(("finger_eta%s_from1" % eta, "scenes/finger.toml", common + ["--eta-from", "1"], SECOND_ORDER))
        return sets
    if which == "plate-cascade":
        return [("plate_levels%s" % levels, "scenes/plate.toml", ["--levels", levels, "--gtol", "1e-5"], ALL)
                for levels in ["1", "3"]]
    sys.exit("unknown set " + which)


def min_normal_sum(out_dir):
    """min |n + n'| over the end path (scripts/fold_measure.py), or None."""
    result = subprocess.run([sys.executable, os.path.join(ROOT, "scripts", "fold_measure.py"), out_dir],
                            capture_output=True, text=True)
    values = [float(v) for v in re.findall(r"min\|n\+n'\| = (\S+)", result.stdout)]
    return min(values) if values else None


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("build")
    parser.add_argument("out")
    parser.add_argument("--set", required=True, choices=["hemisphere", "finger-eta", "finger-continuation", "plate-cascade"])
    parser.add_argument("--jobs", type=int, default=1, help="solves at a time (one thread each)")
    parser.add_argument("--backends", default="", help="comma-separated subset")
    parser.add_argument("--names", default="", help="comma-separated subset of the set's runs, e.g. finger_eta10_from1")
    parser.add_argument("--tag", default="", help="suffix of the file names, e.g. before")
    parser.add_argument("--max-time", default="600")
    parser.add_argument("--max-iter", default="2000")
    args = parser.parse_args()
    os.makedirs(args.out, exist_ok=True)
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    suffix = "_" + args.tag if args.tag else ""
    def run_one(name, scene, extra, backend):
        with tempfile.TemporaryDirectory() as out_dir:
            command = [os.path.join(args.build, "shellnewton"), "solve", os.path.join(ROOT, scene),
                       "--backend", backend, "--max-time", args.max_time, "--max-iter", args.max_iter,
                       "--threads", "1", "--quiet", "--out", out_dir] + extra
            began = time.time()
            exit_status = subprocess.run(command, env=env).returncode
            wall = time.time() - began
            report_path = os.path.join(out_dir, "report.json")
            if not os.path.exists(report_path):
                print(name, backend, "no report, exit status", exit_status)
                return None
            with open(report_path) as f:
                report = json.load(f)
            normal_sum = min_normal_sum(out_dir)
        report["stability_run"] = {"command": " ".join(command[1:3] + command[3:]), "exit_status": exit_status,
                                   "wall_seconds_shared_machine": wall, "min_edge_normal_sum": normal_sum}
        with open(os.path.join(args.out, "%s_%s%s.json" % (name, backend, suffix)), "w") as f:
            json.dump(report, f, indent=1)
        s = report["summary"] if "summary" in report else report
        row = {"scene": name, "backend": backend, "status": s.get("status"), "iterations": s.get("iterations"),
               "E": s.get("path_energy"), "grad_norm": s.get("gradient_norm"),
               "second_order_checked": s.get("second_order_checked"),
               "negative_eigenvalues": s.get("negative_eigenvalues"), "saddle_escapes": s.get("saddle_escapes"),
               "min_edge_normal_sum": normal_sum, "wall_seconds_shared_machine": round(wall, 1),
               "per_level": " ".join("%d:%s:%s" % (l["vertices"], l["status"],
                                                   "-" if l["path_energy"] is None else "%.10g" % l["path_energy"])
                                     for l in report.get("per_level", [])),
               "message": s.get("message")}
        print(",".join(str(row[k]) for k in list(row)[:-1]), flush=True)
        return row

    jobs = [(name, scene, extra, backend) for name, scene, extra, backends in runs(args.set) for backend in backends
            if (not args.backends or backend in args.backends.split(","))
            and (not args.names or name in args.names.split(","))]
    with concurrent.futures.ThreadPoolExecutor(max_workers=args.jobs) as pool:
        rows = [row for row in pool.map(lambda job: run_one(*job), jobs) if row]
    with open(os.path.join(args.out, "%s%s.csv" % (args.set, suffix)), "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


if __name__ == "__main__":
    main()
