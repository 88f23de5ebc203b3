#!/usr/bin/python3
"""Two builds of shellnewton on the same solves, in one session: each round
runs every case with the build before and then with the build after, so that
the machine's drift between rounds hits both alike. Records each run's
report.json figures (wall time, the timings, iterations, factorisations, E)
and writes, per case and build, the medians over the rounds and the ratio
after / before to OUT/compare_<tag>.json and .csv.

    /usr/bin/python3 bench/compare_builds.py BEFORE AFTER OUT --tag TAG --rounds 3 \
        --case "newton=scenes/finger.toml --backend newton --gtol 1.988e-9" ...

BEFORE and AFTER are folders with a `shellnewton` executable (a build folder,
or a copy of an older build's binary with a wrapper that sets its library
path). A case is NAME=ARGUMENTS of `shellnewton solve`; --threads 2 is added
unless the case sets --threads.
"""
import argparse
import csv
import datetime
import json
import os
import shlex
import statistics
import subprocess
import sys
import tempfile

parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
parser.add_argument("before")
parser.add_argument("after")
parser.add_argument("out")
parser.add_argument("--tag", required=True)
parser.add_argument("--rounds", type=int, default=3)
parser.add_argument("--case", action="append", required=True, help="NAME=ARGUMENTS of shellnewton solve")
args = parser.parse_args()

cases = []
for case in args.case:
    name, sep, arguments = case.partition("=")
    if not sep or not name or not arguments.strip():
        sys.exit(f"compare_builds: --case {case!r} is not NAME=ARGUMENTS")
    words = shlex.split(arguments)
    if "--threads" not in words:
        words += ["--threads", "2"]
    cases.append((name, words))
builds = {"before": args.before, "after": args.after}
for label, folder in builds.items():
    if not os.access(os.path.join(folder, "shellnewton"), os.X_OK):
        sys.exit(f"compare_builds: no executable {folder}/shellnewton ({label})")
os.makedirs(args.out, exist_ok=True)

FIELDS = ["status", "iterations", "factorizations", "path_energy", "gradient_norm", "wall_seconds"]
runs = []
with tempfile.TemporaryDirectory() as work:
    for round_ in range(1, args.rounds + 1):
        for name, words in cases:
            for label, folder in builds.items():
                out = os.path.join(work, f"{name}_{label}_{round_}")
                command = [os.path.join(folder, "shellnewton"), "solve", *words, "--out", out, "--quiet"]
                result = subprocess.run(command, capture_output=True, text=True)
                if result.returncode not in (0, 2):
                    sys.exit(f"compare_builds: {' '.join(command)} failed ({result.returncode}): {result.stderr.strip()}")
                report = json.load(open(os.path.join(out, "report.json")))
                run = {"case": name, "build": label, "round": round_, "command": " ".join(command[1:-3])}
                run.update({field: report[field] for field in FIELDS})
                run.update({f"timings.{key}": value for key, value in report["timings"].items()})
                run["levels"] = [{key: level[key] for key in ("vertices", "steps", "iterations", "seconds",
                                                              "refinement_iterations", "refinement_seconds")}
                                 for level in report["per_level"]]
                runs.append(run)
                print(f"round {round_}: {name:<20} {label:<6} {run['status']:<10} {run['wall_seconds']:8.3f} s "
                      f"check {run.get('timings.second_order_check', 0):.3f} s  E = {run['path_energy']:.15g}",
                      flush=True)

rows = []
for name, words in cases:
    medians = {}
    for label in builds:
        mine = [run for run in runs if run["case"] == name and run["build"] == label]
        medians[label] = {key: statistics.median(run[key] for run in mine)
                          for key in mine[0] if key.startswith("timings.") or key == "wall_seconds"}
        medians[label]["iterations"] = statistics.median(run["iterations"] for run in mine)
        medians[label]["statuses"] = sorted({run["status"] for run in mine})
        medians[label]["path_energies"] = sorted({run["path_energy"] for run in mine})
    for key in medians["before"]:
        if key.startswith("timings.") or key == "wall_seconds":
            before, after = medians["before"][key], medians["after"].get(key, 0.0)
            rows.append({"case": name, "quantity": key, "before_median": before, "after_median": after,
                         "ratio": after / before if before > 0 else None})
    rows.append({"case": name, "quantity": "iterations", "before_median": medians["before"]["iterations"],
                 "after_median": medians["after"]["iterations"], "ratio": None})

with open(os.path.join(args.out, f"compare_{args.tag}.json"), "w") as f:
    json.dump({"date": datetime.date.today().isoformat(), "before": args.before, "after": args.after,
               "rounds": args.rounds, "cases": {name: " ".join(words) for name, words in cases},
               "medians": rows, "runs": runs}, f, indent=1)
with open(os.path.join(args.out, f"compare_{args.tag}.csv"), "w", newline="") as f:
    writer = csv.DictWriter(f, fieldnames=["case", "quantity", "before_median", "after_median", "ratio"])
    writer.writeheader()
    writer.writerows(rows)
for row in rows:
    if row["quantity"] in ("wall_seconds", "timings.second_order_check", "timings.factorization", "iterations"):
        ratio = f"{row['ratio']:.3f}" if row["ratio"] is not None else ""
        print(f"{row['case']:<20} {row['quantity']:<28} before {row['before_median']:9.3f}  "
              f"after {row['after_median']:9.3f}  {ratio}")
