#!/usr/bin/python3
"""Stiff bending by continuation in eta: a direct solve at eta = 10 and 100 from the
linear interpolation against a chain 1 -> 10 -> 100 in which each solve starts
(--init) from the minimum of the one before, on the stability matrix's coarse plate
and hemisphere (bench/stability_matrix.py, whose meshes it reads), K = 4,
--gtol 1e-6, one thread, each solve capped at --max-time seconds.

  /usr/bin/python3 bench/eta_continuation.py BUILD OUT [--max-time 30] [--jobs 2]

Writes OUT/eta_continuation.{json,csv}. Used in docs/stability.md ("Stiff bending
by continuation").
"""
import argparse
import concurrent.futures
import csv
import datetime
import json
import os
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MESHES = os.path.join(ROOT, "bench", "results", "stability_matrix", "meshes")
SCENES = {
    "plate": ["--start", os.path.join(ROOT, "data", "plate", "plate121.ply"),
              "--end", os.path.join(ROOT, "data", "plate", "plate121_rolledA.ply")],
    "hemisphere": ["--start", os.path.join(MESHES, "hemisphere", "level_0_start.ply"),
                   "--end", os.path.join(MESHES, "hemisphere", "level_0_end.ply"),
                   "--fixed", os.path.join(MESHES, "hemisphere", "level_0_fixed.txt")],
}
BACKENDS = ["newton", "newton-cg"]
CHAIN = ["1", "10", "100"]


def solve(exe, scene, backend, eta, out, init, max_time):
    command = [exe, "solve", *SCENES[scene], "--steps", "4", "--gtol", "1e-6", "--threads", "1", "--quiet",
               "--max-iter", "100000", "--max-time", str(max_time), "--backend", backend, "--eta", eta,
               "--out", out] + (["--init", init] if init else [])
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    result = subprocess.run(command, capture_output=True, text=True, env=env)
    path = os.path.join(out, "report.json")
    if not os.path.exists(path):
        sys.exit("eta_continuation.py: %s %s eta=%s: %s" % (scene, backend, eta, result.stderr.strip()))
    r = json.load(open(path))
    return {key: r[key] for key in ["status", "iterations", "path_energy", "gradient_norm", "wall_seconds"]}


def chain(exe, scene, backend, max_time):
    """The direct solves and the continuation chain of one scene and backend."""
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for eta in CHAIN[1:]:
            rows.append(dict(scene=scene, backend=backend, eta=eta, start="linear interpolation",
                             **solve(exe, scene, backend, eta, os.path.join(tmp, "direct" + eta), None, max_time)))
        previous = None  # the folder of the last verified minimum, and its eta
        for eta in CHAIN:
            out = os.path.join(tmp, "chain" + eta)
            row = solve(exe, scene, backend, eta, out, previous and previous[0], max_time)
            start = "minimum at eta = " + previous[1] if previous else "linear interpolation"
            rows.append(dict(scene=scene, backend=backend, eta=eta, start=start, **row))
            if row["status"] != "converged":
                break  # the chain goes on only from a verified minimum
            previous = (out, eta)
    return rows


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("build")
    parser.add_argument("out")
    parser.add_argument("--max-time", type=float, default=30)
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    if not os.path.isdir(MESHES):
        sys.exit("eta_continuation.py: run bench/stability_matrix.py first (no %s)" % MESHES)
    exe = os.path.join(os.path.abspath(args.build), "shellnewton")
    os.makedirs(args.out, exist_ok=True)
    began = datetime.datetime.now()
    rows = []
    with concurrent.futures.ThreadPoolExecutor(args.jobs) as pool:
        for part in pool.map(lambda sb: chain(exe, sb[0], sb[1], args.max_time),
                             [(s, b) for s in SCENES for b in BACKENDS]):
            rows += part
    for r in rows:
        print("%-10s %-9s eta=%-4s from %-24s %-18s %6d it. E = %.10g |grad E| = %.3g %.1f s" % (
            r["scene"], r["backend"], r["eta"], r["start"], r["status"], r["iterations"], r["path_energy"],
            r["gradient_norm"], r["wall_seconds"]))
    commit = subprocess.run(["git", "-C", ROOT, "rev-parse", "--short", "HEAD"], capture_output=True,
                            text=True).stdout.strip()
    stamp = {"commit": commit, "date": began.isoformat(timespec="seconds"), "cores": os.cpu_count(),
             "jobs": args.jobs, "max_time": args.max_time,
             "command": "bench/eta_continuation.py " + " ".join(sys.argv[1:])}
    with open(os.path.join(args.out, "eta_continuation.json"), "w") as f:
        json.dump({"stamp": stamp, "runs": rows}, f, indent=1)
    with open(os.path.join(args.out, "eta_continuation.csv"), "w", newline="") as f:
        f.write("# %s, %s, %s\n" % (commit, stamp["date"], stamp["command"]))
        writer = csv.DictWriter(f, ["scene", "backend", "eta", "start", "status", "iterations", "path_energy",
                                    "gradient_norm", "wall_seconds"])
        writer.writeheader()
        writer.writerows(rows)


if __name__ == "__main__":
    main()
