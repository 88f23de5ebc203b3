#!/usr/bin/python3
"""The stability matrix: scenes x bending weight eta x deformation size x backend,
each cell one `shellnewton solve` whose report says whether its end point is a
verified minimum, and which one (distinct minima told apart by their path energy).

The scenes are the bundled ones on coarse meshes (the cascade's simultaneous
decimation, `shellnewton decimate`, or the data's own small plate), so that the
756 cells fit one run: the matrix is about where a method fails, not about speed
(bench/RESULTS.md times the full meshes). Deformation sizes: the end shell as
given; half of it (the middle shell of the K = 4 geodesic at eta = 1e-4, solved
by newton and verified); beyond it (per scene, see BEYOND). Every cell runs with
K = 4, --gtol 1e-6, one thread and the caps --max-time / --max-iter.

  /usr/bin/python3 bench/stability_matrix.py BUILD OUT [--jobs 2] [--max-time 10] [--max-iter 2000]
                                            [--scenes A,B] [--etas A,B] [--backends A,B] [--quick]
                                            [--precondition-every N] [--reference JSON]

--precondition-every N is passed to the dfp and lbfgs cells (their preconditioned form);
--reference JSON (another run's stability_matrix.json) pools that run's verified minima with
this run's when the minima are labelled, so that "A" means the lowest of both (the other
run's cells are not written again).

--quick (the CTest test bench_stability_matrix_quick, label suite): the plate and the
hemisphere, eta 1e-4 and 10, newton and lbfgs, 3 s a cell, so that the driver cannot rot.
Exit status 1 when a cell has no report (the solve failed on its input: the scene is
ill-posed) or an option is bad.

Writes OUT/stability_matrix.{csv,json}, OUT/stability_matrix_<backend>.{png,svg}
(a heat map per backend) and OUT/stability_matrix.md (the table of docs/stability.md);
the meshes it solved and the report.json of every cell stay under OUT/meshes, OUT/runs.
"""
import argparse
import concurrent.futures
import csv
import datetime
import json
import os
import shutil
import subprocess
import sys
import tempfile

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "scripts"))
from fold_measure import read_shell  # noqa: E402  (the binary PLY that solve writes)

BACKENDS = ["newton", "newton-cg", "ipopt", "kinsol", "dfp", "lbfgs"]
ETAS = ["1e-6", "1e-4", "1e-2", "1", "10", "100"]
SIZES = ["given", "half", "beyond"]
STEPS = 4
GTOL = "1e-6"
DATA = os.path.join(ROOT, "data")

# name: (start, end, fixed or None, node factor of a three-level decimation (its coarsest level is solved) or
# None (the meshes as they are), beyond, start scale, end scale).
# beyond: ("extrapolate", t): the end shell start + t (end - start), vertex by vertex;
#         ("turn", degrees): the end shell turned about its own centroid (axis: the start's longest extent); not
#         by a half-turn, whose linear interpolation collapses the middle shell onto the axis (no start path);
#         ("end-scale", s): the end shell scaled by s about the origin.
SCENES = {
    "finger": ("finger/finger0.ply", "finger/finger1.ply", "finger/finger_fixed.txt", 0.4, ("extrapolate", 1.5), 1, 1),
    "finger_free": ("finger/finger0.ply", "finger/finger1.ply", None, 0.4, ("turn", 120), 1, 1),
    "cactus": ("cactus/cactus0.ply", "cactus/cactus1.ply", "cactus/cactus_fixed.txt", 0.25, ("extrapolate", 1.5), 1, 1),
    "plate": ("plate/plate121.ply", "plate/plate121_rolledA.ply", None, None, ("extrapolate", 1.5), 1, 1),
    "hemisphere": ("hemisphere/hemisphere_0.ply", "hemisphere/hemisphere_1.ply", "hemisphere/hemisphere_fixed.txt",
                   0.65, ("extrapolate", 1.5), 1, 1),
    "sphere_growing": ("sphere/sphere_PLY_0.ply", "sphere/sphere_PLY_0.ply", None, 0.2, ("end-scale", 2.0), 1, 2),
    "sphere_shrinking": ("sphere/sphere_PLY_0.ply", "sphere/sphere_PLY_0.ply", None, 0.2, ("end-scale", 0.25), 2, 1),
}


def run(command, **kwargs):
    return subprocess.run(command, capture_output=True, text=True, **kwargs)


def write_ply(path, vertices, faces):
    with open(path, "w") as f:
        f.write("ply\nformat ascii 1.0\nelement vertex %d\nproperty double x\nproperty double y\nproperty double z\n"
                "element face %d\nproperty list uchar int vertex_index\nend_header\n" % (len(vertices), len(faces)))
        for v in vertices:
            f.write("%r %r %r\n" % tuple(float(c) for c in v))
        for t in faces:
            f.write("3 %d %d %d\n" % tuple(t))


def read_any(path):
    """Vertices and faces of a PLY as solve or decimate wrote it (binary) or as written here (ascii)."""
    with open(path, "rb") as f:
        head = f.read(64)
    if b"ascii" not in head:
        return read_shell(path)
    lines = open(path).read().split("\n")
    end = lines.index("end_header")
    nv = int(next(l for l in lines if l.startswith("element vertex")).split()[2])
    nf = int(next(l for l in lines if l.startswith("element face")).split()[2])
    v = np.array([[float(c) for c in l.split()[:3]] for l in lines[end + 1:end + 1 + nv]])
    faces = np.array([[int(c) for c in l.split()[1:4]] for l in lines[end + 1 + nv:end + 1 + nv + nf]])
    return v, faces


def rotate(v, start, degrees):
    axis_extent = start.max(axis=0) - start.min(axis=0)
    axis = np.zeros(3)
    axis[int(np.argmax(axis_extent))] = 1.0
    a = np.radians(degrees)
    cross = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    rotation = np.cos(a) * np.eye(3) + np.sin(a) * cross + (1 - np.cos(a)) * np.outer(axis, axis)  # Rodrigues
    centroid = v.mean(axis=0)
    return (v - centroid) @ rotation.T + centroid


def solve_command(exe, start, end, fixed, out, extra, start_scale=1, end_scale=1):
    command = [exe, "solve", "--start", start, "--end", end, "--steps", str(STEPS), "--threads", "1", "--quiet",
               "--out", out] + extra
    if fixed:
        command += ["--fixed", fixed]
    if start_scale != 1:
        command += ["--start-scale", str(start_scale)]
    if end_scale != 1:
        command += ["--end-scale", str(end_scale)]
    return command


def prepare(exe, name, out):
    """The coarse pair of a scene and its three end shells: {size: (start, end, fixed, start_scale, end_scale)}."""
    start, end, fixed, reduction, beyond, start_scale, end_scale = SCENES[name]
    folder = os.path.join(out, "meshes", name)
    os.makedirs(folder, exist_ok=True)
    start, end = os.path.join(DATA, start), os.path.join(DATA, end)
    fixed = os.path.join(DATA, fixed) if fixed else None
    if reduction is not None:
        command = [exe, "decimate", "--start", start, "--end", end, "--levels", "3", "--reduction", str(reduction),
                   "--out", folder]
        if fixed:
            command += ["--fixed", fixed]
        result = run(command)
        if result.returncode != 0:
            sys.exit("decimate %s failed: %s" % (name, result.stderr.strip()))
        for f in os.listdir(folder):  # the finer levels are not solved
            if f.startswith("level_") and not f.startswith("level_0_"):
                os.remove(os.path.join(folder, f))
        start, end = os.path.join(folder, "level_0_start.ply"), os.path.join(folder, "level_0_end.ply")
        fixed = os.path.join(folder, "level_0_fixed.txt") if fixed else None
    v0, faces = read_any(start)
    v1, _ = read_any(end)
    cases = {"given": (start, end, fixed, start_scale, end_scale)}

    if beyond[0] == "end-scale":
        cases["beyond"] = (start, end, fixed, start_scale, beyond[1])
    else:
        far = v0 + beyond[1] * (v1 - v0) if beyond[0] == "extrapolate" else rotate(v1, v0, beyond[1])
        path = os.path.join(folder, "beyond_end.ply")
        write_ply(path, far, faces)
        cases["beyond"] = (start, path, fixed, start_scale, end_scale)

    with tempfile.TemporaryDirectory() as tmp:  # only its report is kept
        middle = os.path.join(tmp, "out")
        command = solve_command(exe, start, end, fixed, middle, ["--backend", "newton", "--eta", "1e-4", "--gtol", GTOL],
                        start_scale, end_scale)
        result = run(command)
        report_path = os.path.join(middle, "report.json")
        report = json.load(open(report_path)) if os.path.exists(report_path) else {}
        if report.get("status") != "converged":
            sys.exit("the K = %d geodesic of %s did not converge: %s"
                     % (STEPS, name, report.get("message", result.stderr.strip())))
        shutil.copy(report_path, os.path.join(folder, "half_geodesic_report.json"))
        half = sorted(f for f in os.listdir(middle) if f.startswith("shell_") and f.endswith(".ply"))[STEPS // 2]
        vh, _ = read_shell(os.path.join(middle, half))
    path = os.path.join(folder, "half_end.ply")
    write_ply(path, vh, faces)  # as solved, in the scaled frame: the start keeps its scale, the end is this shell
    cases["half"] = (start, path, fixed, start_scale, 1)
    return cases, len(v0)


def cell(exe, out, scene, size, case, eta, backend, max_time, max_iter, precondition_every):
    start, end, fixed, start_scale, end_scale = case
    stem = "%s_%s_eta%s_%s" % (scene, size, eta, backend)
    with tempfile.TemporaryDirectory() as tmp:
        solve_out = os.path.join(tmp, "out")
        extra = ["--backend", backend, "--eta", eta, "--gtol", GTOL, "--max-time", str(max_time),
                 "--max-iter", str(max_iter)]
        if precondition_every and backend in ("dfp", "lbfgs"):
            extra += ["--precondition-every", str(precondition_every)]
        command = solve_command(exe, start, end, fixed, solve_out, extra, start_scale, end_scale)
        env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
        result = run(command, env=env)
        report_path = os.path.join(solve_out, "report.json")
        report = json.load(open(report_path)) if os.path.exists(report_path) else None
    row = {"scene": scene, "size": size, "eta": eta, "backend": backend, "exit_status": result.returncode}
    if report is None:
        row.update(status="error", message=(result.stderr.strip().splitlines() or ["no report"])[-1])
        return row
    report["history"] = report.get("history", [])[-3:]  # keep the files small: the last iterations only
    with open(os.path.join(out, "runs", stem + ".json"), "w") as f:
        json.dump(report, f, indent=1)
    row.update({key: report.get(key) for key in
                ["status", "iterations", "path_energy", "gradient_norm", "second_order_checked",
                 "negative_eigenvalues", "lowest_eigenvalue", "saddle_escapes", "wall_seconds", "message"]})
    row["verified_minimum"] = report.get("status") == "converged"
    return row


def label_minima(rows, reference=()):
    """Minimum A, B, ... per (scene, size, eta): distinct verified minima by path energy (1e-6 relative),
    among rows and the reference rows (another run's)."""
    groups = {}
    for row in list(rows) + [dict(r) for r in reference]:
        if row.get("verified_minimum"):
            groups.setdefault((row["scene"], row["size"], row["eta"]), []).append(row)
    for members in groups.values():
        levels = []
        for row in sorted(members, key=lambda r: r["path_energy"]):
            if not levels or row["path_energy"] > levels[-1] * (1 + 1e-6):
                levels.append(row["path_energy"])
            row["minimum"] = chr(ord("A") + len(levels) - 1)


CATEGORIES = [("lowest minimum", "#1a9850"), ("other minimum", "#a6d96a"), ("saddle", "#fee08b"),
              ("stopped: time/iterations", "#fdae61"), ("failed", "#d73027"), ("error", "#555555")]


def category(row):
    if row.get("verified_minimum"):
        return 0 if row.get("minimum") == "A" else 1
    status = row.get("status")
    if status == "saddle":
        return 2
    if status in ("time_limit", "max_iterations"):
        return 3
    if status in ("error", None):
        return 5
    return 4


def charts(rows, out, scenes, backends, etas):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch
    cmap = ListedColormap([c for _, c in CATEGORIES])
    index = {(r["scene"], r["size"], r["eta"], r["backend"]): r for r in rows}
    row_labels = ["%s, %s" % (s, z) for s in scenes for z in SIZES]
    for backend in backends:
        grid = np.full((len(row_labels), len(etas)), np.nan)
        fig, ax = plt.subplots(figsize=(7.5, 0.32 * len(row_labels) + 1.6))
        for i, (s, z) in enumerate((s, z) for s in scenes for z in SIZES):
            for j, eta in enumerate(etas):
                r = index.get((s, z, eta, backend))
                if r is None:
                    continue
                grid[i, j] = category(r)
                text = r.get("minimum") or str(r.get("status", "?")).replace("_", " ")[:12]
                it = r.get("iterations")
                ax.text(j, i, "%s %s" % (text, it if it is not None else ""), ha="center", va="center", fontsize=6)
        ax.imshow(grid, cmap=cmap, vmin=-0.5, vmax=len(CATEGORIES) - 0.5, aspect="auto")
        ax.set_xticks(range(len(etas)), ["η = " + e for e in etas], fontsize=8)
        ax.set_yticks(range(len(row_labels)), row_labels, fontsize=7)
        ax.set_title("%s: end point of each solve (K = %d, gtol %s; text: minimum or status, iterations)"
                     % (backend, STEPS, GTOL), fontsize=8)
        ax.legend(handles=[Patch(color=c, label=l) for l, c in CATEGORIES], fontsize=6, loc="upper left",
                  bbox_to_anchor=(1.01, 1.0))
        fig.tight_layout()
        for ext in ("png", "svg"):
            fig.savefig(os.path.join(out, "stability_matrix_%s.%s" % (backend, ext)), dpi=130)
        plt.close(fig)


def markdown(rows, scenes, backends, etas, vertices):
    index = {(r["scene"], r["size"], r["eta"], r["backend"]): r for r in rows}
    lines = ["| scene (vertices) | size | η | " + " | ".join(backends) + " |",
             "|---|---|---|" + "---|" * len(backends)]
    for s in scenes:
        for z in SIZES:
            for eta in etas:
                cells = []
                for b in backends:
                    r = index.get((s, z, eta, b))
                    if r is None:
                        cells.append("")
                    elif r.get("verified_minimum"):
                        cells.append("%s %d" % (r["minimum"], r["iterations"]))
                    else:
                        cells.append("%s %s" % (r.get("status"), r.get("iterations", "")))
                lines.append("| %s (%d) | %s | %s | %s |" % (s, vertices[s], z, eta, " | ".join(cells)))
    return "\n".join(lines) + "\n"


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("build")
    parser.add_argument("out")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--max-time", type=float, default=10)
    parser.add_argument("--max-iter", type=int, default=2000)
    parser.add_argument("--scenes", default=",".join(SCENES))
    parser.add_argument("--backends", default=",".join(BACKENDS))
    parser.add_argument("--etas", default=",".join(ETAS))
    parser.add_argument("--quick", action="store_true", help="a small matrix that exercises every step")
    parser.add_argument("--precondition-every", type=int, default=0, help="dfp, lbfgs: their preconditioned form")
    parser.add_argument("--reference", default="", help="another run's stability_matrix.json: its minima count too")
    args = parser.parse_args()
    if args.quick:
        args.scenes, args.etas, args.backends, args.max_time = "plate,hemisphere", "1e-4,10", "newton,lbfgs", 3
    exe = os.path.join(os.path.abspath(args.build), "shellnewton")
    scenes, backends, etas = args.scenes.split(","), args.backends.split(","), args.etas.split(",")
    for name, chosen, known in (("scene", scenes, SCENES), ("backend", backends, BACKENDS), ("eta", etas, ETAS)):
        for c in chosen:
            if c not in known:
                sys.exit("stability_matrix.py: unknown %s '%s' (known: %s)" % (name, c, ", ".join(known)))
    os.makedirs(os.path.join(args.out, "runs"), exist_ok=True)
    began = datetime.datetime.now()
    cases, vertices = {}, {}
    for s in scenes:
        cases[s], vertices[s] = prepare(exe, s, args.out)
        print("prepared %s: %d vertices" % (s, vertices[s]), flush=True)
    jobs = [(s, z, eta, b) for s in scenes for z in SIZES for eta in etas for b in backends]
    rows = []
    with concurrent.futures.ThreadPoolExecutor(args.jobs) as pool:
        futures = [pool.submit(cell, exe, args.out, s, z, cases[s][z], eta, b, args.max_time, args.max_iter,
                               args.precondition_every)
                   for s, z, eta, b in jobs]
        for n, future in enumerate(concurrent.futures.as_completed(futures), 1):
            row = future.result()
            rows.append(row)
            print("%d/%d %s %s eta=%s %s: %s %s" % (n, len(jobs), row["scene"], row["size"], row["eta"],
                                                   row["backend"], row.get("status"), row.get("iterations")),
                  flush=True)
    order = {key: i for i, key in enumerate(jobs)}
    rows.sort(key=lambda r: order[(r["scene"], r["size"], r["eta"], r["backend"])])
    reference = json.load(open(args.reference))["cells"] if args.reference else []
    label_minima(rows, reference)
    commit = run(["git", "-C", ROOT, "rev-parse", "--short", "HEAD"]).stdout.strip()
    stamp = {"commit": commit, "date": began.isoformat(timespec="seconds"), "cores": os.cpu_count(),
             "jobs": args.jobs, "steps": STEPS, "gtol": GTOL, "max_time": args.max_time, "max_iter": args.max_iter,
             "precondition_every": args.precondition_every, "reference": args.reference,
             "vertices": vertices, "beyond": {s: SCENES[s][4] for s in scenes},
             "command": "bench/stability_matrix.py " + " ".join(sys.argv[1:]),
             "seconds": (datetime.datetime.now() - began).total_seconds()}
    with open(os.path.join(args.out, "stability_matrix.json"), "w") as f:
        json.dump({"stamp": stamp, "cells": rows}, f, indent=1)
    fields = ["scene", "size", "eta", "backend", "status", "verified_minimum", "minimum", "iterations", "path_energy",
              "gradient_norm", "negative_eigenvalues", "lowest_eigenvalue", "saddle_escapes", "wall_seconds",
              "exit_status", "message"]
    with open(os.path.join(args.out, "stability_matrix.csv"), "w", newline="") as f:
        writer = csv.DictWriter(f, fields, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
    with open(os.path.join(args.out, "stability_matrix.md"), "w") as f:
        f.write(markdown(rows, scenes, backends, etas, vertices))
    charts(rows, args.out, scenes, backends, etas)
    counts = {}
    for r in rows:
        name = CATEGORIES[category(r)][0]
        counts[name] = counts.get(name, 0) + 1
    print("cells: %d in %.0f s; %s" % (len(rows), stamp["seconds"], counts))
    errors = [r for r in rows if r.get("status") == "error"]
    for r in errors:
        print("stability_matrix.py: %s %s eta=%s %s: no report: %s" % (r["scene"], r["size"], r["eta"], r["backend"],
                                                                      r["message"]), file=sys.stderr)
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
