#!/usr/bin/python3
"""Portable against -march=native: two builds of the same sources, compared in
one session. Runs, alternately ROUNDS times per build, bench_energy (E, grad E
and the Hessian of the finger path, medians of the wall and the CPU time per
call) and bench_newton on one thread (newton on the finger with fixed base;
its CPU time from the kernel's accounting of the process). Writes, per
quantity, the median over the rounds for each build and the ratio portable /
native to OUT/native_vs_portable.json and .csv. CPU times on one thread are
the figures to compare on a shared machine: other processes lengthen the wall
time, hardly the CPU time.

    cmake -S . -B build-portable -DCMAKE_BUILD_TYPE=Release -DSHELLNEWTON_NATIVE=OFF
    cmake -S . -B build-native   -DCMAKE_BUILD_TYPE=Release -DSHELLNEWTON_NATIVE=ON
    cmake --build build-portable --target bench_energy bench_newton   (likewise build-native)
    /usr/bin/python3 bench/native_vs_portable.py build-portable build-native bench/results [ROUNDS]
"""
import csv
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile

portable, native, out = sys.argv[1:4]
rounds = int(sys.argv[4]) if len(sys.argv) > 4 else 3
builds = {"portable": portable, "native": native}


def run(command):
    """Runs `command` with its output to a log; returns the CPU seconds (user + system) of the process."""
    with open(os.path.join(os.path.dirname(command[-1]), "log.txt"), "a") as log:
        child = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT)
        _, status, usage = os.wait4(child.pid, 0)
    if status != 0:
        sys.exit(f"{' '.join(command)} failed ({status})")
    return usage.ru_utime + usage.ru_stime


energy = {b: [] for b in builds}
newton = {b: [] for b in builds}
with tempfile.TemporaryDirectory() as work:
    for r in range(rounds):
        for build, folder in builds.items():
            run_dir = os.path.join(work, build, str(r))
            os.makedirs(run_dir)
            print(f"round {r + 1}/{rounds}: {build}", flush=True)
            run([f"{folder}/bench/bench_energy", "--repeats", "21", "--out", run_dir])
            energy[build].append(json.load(open(f"{run_dir}/bench_energy.json")))
            cpu = run([f"{folder}/bench/bench_newton", "--threads", "1", "--out", run_dir])
            report = json.load(open(f"{run_dir}/bench_newton.json"))
            newton[build].append({"cpu_seconds": cpu, "wall_seconds": report["wall_seconds"],
                                  "iterations": report["iterations"], "cpu_seconds_per_iteration": cpu / report["iterations"],
                                  "path_energy": report["path_energy"], "status": report["status"]})

rows = []
for i, first in enumerate(energy["portable"][0]):
    for quantity, label in (("energy", "E"), ("gradient", "grad E"), ("hessian", "Hessian")):
        for clock in ("cpu", "wall"):
            key = f"{quantity}_cpu_seconds" if clock == "cpu" else f"{quantity}_seconds"
            row = {"benchmark": "bench_energy", "quantity": label, "clock": clock, "scene": first["scene"],
                   "threads": first["threads"]}
            for b in builds:
                row[f"{b}_runs"] = [run_[i][key] for run_ in energy[b]]
            rows.append(row)
for key, clock, label in (("cpu_seconds", "cpu", "newton solve"), ("cpu_seconds_per_iteration", "cpu", "newton per iteration"),
                          ("wall_seconds", "wall", "newton solve")):
    row = {"benchmark": "bench_newton", "quantity": label, "clock": clock, "scene": "fixed base", "threads": 1}
    for b in builds:
        row[f"{b}_runs"] = [n[key] for n in newton[b]]
    rows.append(row)
for row in rows:
    for b in builds:
        row[f"{b}_seconds"] = statistics.median(row[f"{b}_runs"])
    row["portable_over_native"] = row["portable_seconds"] / row["native_seconds"]

cpu = next((line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo") if line.startswith("model name")), "")
result = {"machine": {"cpu": cpu, "cores": os.cpu_count(), "system": platform.platform(),
                      "load_average_at_end": os.getloadavg()},
          "rounds": rounds, "newton_runs": newton, "rows": rows}
os.makedirs(out, exist_ok=True)
json.dump(result, open(os.path.join(out, "native_vs_portable.json"), "w"), indent=1)
columns = ["benchmark", "quantity", "clock", "scene", "threads", "portable_seconds", "native_seconds", "portable_over_native"]
with open(os.path.join(out, "native_vs_portable.csv"), "w", newline="") as f:
    w = csv.writer(f)
    w.writerow(columns)
    for r in rows:
        w.writerow([r[c] if not isinstance(r[c], float) else f"{r[c]:.6g}" for c in columns])
print(f"{'benchmark':13} {'quantity':21} {'clock':5} {'scene':11} {'thr':>3} {'portable':>10} {'native':>10} {'ratio':>6}")
for r in rows:
    print(f"{r['benchmark']:13} {r['quantity']:21} {r['clock']:5} {r['scene']:11} {r['threads']:>3} "
          f"{r['portable_seconds']:10.4g} {r['native_seconds']:10.4g} {r['portable_over_native']:6.3f}")
for b in builds:
    print(b, "newton:", [(n["iterations"], n["status"]) for n in newton[b]])
print(f"wrote {out}/native_vs_portable.json and .csv")
