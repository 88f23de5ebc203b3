"""Times `shellnewton render` on a solved path.

Usage: /usr/bin/python3 bench/bench_render.py SHELLNEWTON DIR [--out bench/results] [--repeats N]

SHELLNEWTON is the executable, DIR a solve's output folder (e.g. the finger:
`shellnewton solve scenes/finger.toml --out shellnewton-out`). Measures, N
times each: the whole command (wall and CPU seconds of its processes), and
inside one Python process the parts of render.py (reading the shells, the
strip, the superimposed view). Prints the medians and writes
bench_render.json and bench_render.csv into --out.
"""

import argparse
import csv
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time


def children_cpu():
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def time_command(executable, directory, out_dir, repeats):
    rows = []
    for repeat in range(repeats):
        cpu, start = children_cpu(), time.perf_counter()
        subprocess.run([executable, "render", directory, "--out", os.path.join(out_dir, "bench")], check=True,
                       stdout=subprocess.DEVNULL)
        rows.append({"part": "command", "repeat": repeat, "wall_seconds": time.perf_counter() - start,
                     "cpu_seconds": children_cpu() - cpu})
    return rows


def time_parts(render, directory, out_dir, repeats):
    rows = []
    for repeat in range(repeats):
        def timed(part, call):
            cpu, start = time.process_time(), time.perf_counter()
            result = call()
            rows.append({"part": part, "repeat": repeat, "wall_seconds": time.perf_counter() - start,
                         "cpu_seconds": time.process_time() - cpu})
            return result
        report, shells, faces, properties = timed("read", lambda: render.read_path(directory))
        camera = render.Camera(shells)
        timed("strip", lambda: render.draw_strip(os.path.join(out_dir, "strip.png"), directory, report, "w_mem",
                                                 shells, faces, properties, camera))
        timed("superimposed", lambda: render.draw_superimposed(os.path.join(out_dir, "sup.png"), directory, report,
                                                               shells, faces, camera))
    return rows


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("executable")
    parser.add_argument("directory")
    parser.add_argument("--out", default="bench/results")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    if not os.access(args.out, os.W_OK):
        sys.exit("bench_render: %s: cannot write there" % args.out)
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "src", "cli"))
    import render

    with open(os.path.join(args.directory, "report.json"), encoding="utf-8") as file:
        report = json.load(file)
    load = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as scratch:
        rows = time_command(args.executable, args.directory, scratch, args.repeats)
        rows += time_parts(render, args.directory, scratch, args.repeats)
    medians = {}
    for part in ("command", "read", "strip", "superimposed"):
        chosen = [r for r in rows if r["part"] == part]
        medians[part] = {"wall_seconds": statistics.median(r["wall_seconds"] for r in chosen),
                         "cpu_seconds": statistics.median(r["cpu_seconds"] for r in chosen)}
        print("%-13s wall %.2f s  cpu %.2f s  (median of %d)" % (
            part, medians[part]["wall_seconds"], medians[part]["cpu_seconds"], len(chosen)))
    import matplotlib
    result = {"directory": args.directory, "shells": len(report["shells"]), "vertices": report["vertices"],
              "faces": report["faces"], "repeats": args.repeats, "matplotlib": matplotlib.__version__,
              "load_average_at_start": load, "medians": medians, "runs": rows}
    with open(os.path.join(args.out, "bench_render.json"), "w", encoding="utf-8") as file:
        json.dump(result, file, indent=2)
        file.write("\n")
    with open(os.path.join(args.out, "bench_render.csv"), "w", newline="", encoding="utf-8") as file:
        writer = csv.DictWriter(file, fieldnames=["part", "repeat", "wall_seconds", "cpu_seconds"])
        writer.writeheader()
        writer.writerows(rows)


if __name__ == "__main__":
    main()
