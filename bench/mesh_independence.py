#!/usr/bin/python3
"""Mesh independence: the paper's Fig. 12 (Heeren, Rumpf, Wardetzky, Wirth 2012).

The paper solves the geodesic between the flat and the rolled plate on a regular
and on an irregular mesh of about 1100 nodes (eta = 0.001) and finds path energies
18 % apart but similar shapes. This script repeats that:

  (a) the irregular mesh: the unit square's boundary split into jittered segments,
      the interior filled by seeded Poisson-disk sampling (Bridson's dart throwing,
      minimum distance r, r tuned to about --target vertices), triangulated by our
      own Bowyer-Watson Delaunay; faces counter-clockwise in the xy plane, i.e. the
      same normal sign (+z) as data/plate/plate4SD.ply;
  (b) its rolled state: plate4SD_rolledA is, to its 8 stored digits, the analytic map
      rolling the plate about an axis along y into a cylinder of circumference 1
      (radius 1/(2 pi), line x = 0.5 fixed; rolledB the same about x). We apply that
      map to the irregular mesh's vertices (not a piecewise-linear interpolation of
      the regular one), so both meshes sample the same continuous end shape; the
      deviation of the regular file from the map is recorded;
  (c) solves both paths (regular: plate4SD -> rolledA; irregular: its own pair) with
      the CLI: newton, eta 1e-3, K = 8, --gtol 1e-8, --threads 1, from the linear
      interpolation; a solve that does not converge is repeated with the multilevel
      cascade (--levels auto, newton on every level); both attempts are recorded;
  (d) compares path energies (the paper: 18 %), also the one-step energies
      W[flat, rolled] (K = 1, no unknowns), and shells: for each shell k the largest
      and the RMS distance between irregular shell k's vertices and regular shell k
      evaluated at those vertices' flat-domain points (barycentric interpolation in
      the flat regular triangle that contains them), relative to the plate's size 1,
      after the best rigid motion of the irregular shell: W[S', S] does not change
      when S alone moves rigidly, so each interior shell of a geodesic is defined only
      up to one (rigid_gauge_check: the first regular path solved again through the
      multilevel cascade, the same E, shells apart until aligned). The unaligned
      distances are kept too. Shell 0 is 0 up to round-off;
      shell K is the interpolation error of the regular end mesh (its chords against
      the cylinder): the floor of the measure. Step energies from report.json;
  (e) writes mesh_independence.{json,csv,png,svg} into --out (default bench/results).

The generated meshes are deterministic (--seed) and are written only to the work
folder (a temporary one unless --work is given), not into the repository.

    export OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1
    /usr/bin/python3 bench/mesh_independence.py [--build build] [--ends A,B] [--work DIR] [--out DIR] [--quick]
"""
import argparse
import csv
import datetime
import hashlib
import json
import os
import pathlib
import platform
import shlex
import subprocess
import sys
import tempfile
import time

import numpy as np

from icosphere_symmetry import read_ply  # ASCII, and the binary PLY the CLI writes

root = pathlib.Path(__file__).resolve().parent.parent
parser = argparse.ArgumentParser()
parser.add_argument("--build", default=str(root / "build"), help="folder with the shellnewton CLI")
parser.add_argument("--ends", default="A,B", help="rolled states: A (about y), B (about x)")
parser.add_argument("--seed", type=int, default=12)
parser.add_argument("--target", type=int, default=1100, help="vertices of the irregular mesh, about")
parser.add_argument("--eta", type=float, default=1e-3)
parser.add_argument("--steps", type=int, default=8)
parser.add_argument("--gtol", type=float, default=1e-8)
parser.add_argument("--backend", default="newton")
parser.add_argument("--threads", type=int, default=1)
parser.add_argument("--work", help="folder for meshes and solves (default: a temporary one)")
parser.add_argument("--out", default=str(root / "bench/results"), help="folder for the results and the chart")
parser.add_argument("--quick", action="store_true", help="rolledA only, K = 2: exercises every step in seconds")
args = parser.parse_args()
if args.quick:
    args.ends, args.steps = "A", 2


# ---------------------------------------------------------------- PLY
def write_ply(path, V, F):
    with open(path, "w") as f:
        f.write(f"ply\nformat ascii 1.0\nelement vertex {len(V)}\nproperty double x\nproperty double y\n"
                f"property double z\nelement face {len(F)}\nproperty list uchar int vertex_index\nend_header\n")
        np.savetxt(f, V, fmt="%.17g")
        np.savetxt(f, np.c_[np.full(len(F), 3), F], fmt="%d")


# ---------------------------------------------------------------- irregular mesh
def square_points(r, rng):
    """Boundary of [0,1]^2 in jittered segments of about 1.3 r, interior by Poisson-disk sampling."""
    m = max(2, round(1 / (1.3 * r)))
    t = (np.arange(1, m) + rng.uniform(-0.25, 0.25, m - 1)) / m          # interior points of an edge
    edges = [np.c_[t, 0 * t], np.c_[1 + 0 * t, t], np.c_[1 - t, 1 + 0 * t], np.c_[0 * t, 1 - t]]
    boundary = np.vstack([[[0, 0]], edges[0], [[1, 0]], edges[1], [[1, 1]], edges[2], [[0, 1]], edges[3]])
    P = list(boundary)
    active = list(range(len(P)))
    while active:                                                      # Bridson: 30 darts per active point
        i = active[rng.integers(len(active))]
        rad = r * np.sqrt(rng.uniform(1, 4, 30))
        ang = rng.uniform(0, 2 * np.pi, 30)
        C = P[i] + np.c_[rad * np.cos(ang), rad * np.sin(ang)]
        C = C[(C.min(1) >= 0.5 * r) & (C.max(1) <= 1 - 0.5 * r)]        # keep 0.5 r off the boundary
        Q = np.array(P)
        ok = [c for c in C if ((Q - c) ** 2).sum(1).min() >= r * r]
        if ok:
            P.append(ok[0])
            active.append(len(P) - 1)
        else:
            active.remove(i)
    return np.array(P)


def circumcircles(X, T):
    a, b, c = X[T[:, 0]], X[T[:, 1]], X[T[:, 2]]
    b, c = b - a, c - a
    d = 2 * (b[:, 0] * c[:, 1] - b[:, 1] * c[:, 0])
    bb, cc = (b ** 2).sum(1), (c ** 2).sum(1)
    u = np.c_[c[:, 1] * bb - b[:, 1] * cc, b[:, 0] * cc - c[:, 0] * bb] / d[:, None]
    return a + u, (u ** 2).sum(1)


def delaunay(P):
    """Bowyer-Watson: insert points one by one into a huge super triangle, replacing the
    triangles whose circumcircle contains the point by a fan around it. Counter-clockwise."""
    n = len(P)
    c, d = P.mean(0), np.ptp(P, 0).max()
    X = np.vstack([P, c + d * np.array([[-50, -30], [50, -30], [0, 60]])])
    T = np.array([[n, n + 1, n + 2]])
    cen, r2 = circumcircles(X, T)
    for i in range(n):
        bad = ((cen - X[i]) ** 2).sum(1) < r2
        E = T[bad][:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)              # oriented edges of the cavity
        key = E[:, 0] * (n + 3) + E[:, 1]
        hull = E[~np.isin(E[:, 1] * (n + 3) + E[:, 0], key)]          # edges without their reverse
        new = np.c_[hull, np.full(len(hull), i)]
        nc, nr = circumcircles(X, new)
        T, cen, r2 = np.vstack([T[~bad], new]), np.vstack([cen[~bad], nc]), np.r_[r2[~bad], nr]
    return T[(T < n).all(1)]


def angles(V, F):
    """Interior angles (degrees), one row per face."""
    out = []
    for i in range(3):
        a, b, c = V[F[:, i]], V[F[:, (i + 1) % 3]], V[F[:, (i + 2) % 3]]
        u, v = b - a, c - a
        cos = (u * v).sum(1) / np.linalg.norm(u, axis=1) / np.linalg.norm(v, axis=1)
        out.append(np.degrees(np.arccos(np.clip(cos, -1, 1))))
    return np.array(out).T


def mesh_stats(V, F):
    A = angles(V, F)
    E = np.unique(np.sort(np.r_[F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]], 1), axis=0)
    L = np.linalg.norm(V[E[:, 0]] - V[E[:, 1]], axis=1)
    n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    return {"vertices": len(V), "faces": len(F), "edges": len(E),
            "min_angle_deg": A.min(), "max_angle_deg": A.max(),
            "edge_length_min": L.min(), "edge_length_mean": L.mean(), "edge_length_max": L.max(),
            "area": 0.5 * np.linalg.norm(n, axis=1).sum(), "normals_positive_z": bool((n[:, 2] > 0).all())}


def roll(P, axis):
    """The plate rolled about the line through (0.5, 0.5, 1/(2 pi)) perpendicular to `axis`:
    a cylinder of circumference 1 (the edges axis = 0 and axis = 1 meet on top)."""
    t = 2 * np.pi * (P[:, axis] - 0.5)
    Q = np.c_[P[:, :2], 0 * t].astype(float)
    Q[:, axis] = 0.5 + np.sin(t) / (2 * np.pi)
    Q[:, 2] = (1 - np.cos(t)) / (2 * np.pi)
    return Q


def locate(V, F, Q):
    """For each point of Q (xy), the face of the flat mesh (V, F) that contains it and
    the barycentric coordinates there (the face whose smallest coordinate is largest)."""
    a, b, c = V[F[:, 0], :2], V[F[:, 1], :2], V[F[:, 2], :2]
    det = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    q = Q[:, None, :2] - a[None]
    l1 = (q[..., 0] * (c[:, 1] - a[:, 1]) - q[..., 1] * (c[:, 0] - a[:, 0])) / det
    l2 = ((b[:, 0] - a[:, 0]) * q[..., 1] - (b[:, 1] - a[:, 1]) * q[..., 0]) / det
    L = np.stack([1 - l1 - l2, l1, l2], -1)
    f = L.min(-1).argmax(1)
    bary = L[np.arange(len(Q)), f]
    assert bary.min() > -1e-9, "a point outside the flat mesh"
    return f, bary


def align(X, Y):
    """X moved by the rigid motion that brings it closest to Y (least squares, Kabsch)."""
    cx, cy = X.mean(0), Y.mean(0)
    U, _, Wt = np.linalg.svd((X - cx).T @ (Y - cy))
    R = Wt.T @ np.diag([1, 1, np.sign(np.linalg.det(Wt.T @ U.T))]) @ U.T
    return (X - cx) @ R.T + cy


# ---------------------------------------------------------------- solves
def run(start, end, out, steps, extra=()):
    cmd = [str(pathlib.Path(args.build) / "shellnewton"), "solve", "--start", str(start), "--end", str(end),
           "--eta", repr(args.eta), "--steps", str(steps), "--gtol", repr(args.gtol), "--backend", args.backend,
           *extra, "--out", str(out), "--quiet", "--threads", str(args.threads)]
    t0 = time.time()
    rc = subprocess.run(cmd).returncode
    rep = json.load(open(out / "report.json"))
    keys = ["status", "path_energy", "iterations", "gradient_norm", "wall_seconds", "unknowns", "message",
            "negative_eigenvalues", "step_energies", "step_membrane", "step_bending"]
    return dict({k: rep.get(k) for k in keys}, exit_status=rc, process_seconds=time.time() - t0,
                command=shlex.join(cmd)), rep


def solve(start, end, out):
    """The path with K = --steps from the linear interpolation; if that does not converge,
    again with the multilevel cascade (--levels auto, the same backend on every level).
    Also the one-step energy W[start, end] (K = 1: no unknowns)."""
    res, rep = run(start, end, out, args.steps)
    attempts = [res]
    if res["exit_status"] != 0:
        print(f"  {out.name}: {res['status']} (exit {res['exit_status']}), E = {res['path_energy']:.6g}; "
              "again with --levels auto", flush=True)
        res, rep = run(start, end, out, args.steps, ["--levels", "auto"])
        attempts.append(res)
    res = dict(res, attempts=attempts)
    one, _ = run(start, end, out.with_name(out.name + "_K1"), 1)
    res["one_step_energy"] = one["path_energy"]
    shells = [read_ply(out / s)[0] for s in rep["shells"]]
    print(f"  {out.name}: {res['status']} (exit {res['exit_status']}), E = {res['path_energy']:.10g}, "
          f"{res['iterations']} iterations, |grad| {res['gradient_norm']:.2e}, {res['process_seconds']:.1f} s; "
          f"W[start, end] = {one['path_energy']:.10g}", flush=True)
    return res, shells


def stamp():
    git = lambda *a: subprocess.run(["git", "-C", str(root), *a], capture_output=True, text=True).stdout.strip()
    cli = pathlib.Path(args.build) / "shellnewton"
    cpu = next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")), "")
    return {"commit": git("rev-parse", "--short", "HEAD"), "uncommitted_changes": bool(git("status", "--porcelain")),
            "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
            "cores": os.cpu_count(), "cpu": cpu, "machine": platform.machine(),
            "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS"),
            "OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS"),
            "cli": str(cli), "cli_sha256": hashlib.sha256(cli.read_bytes()).hexdigest()[:16],
            "cli_modified": datetime.datetime.fromtimestamp(cli.stat().st_mtime, datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
            "command": shlex.join(["/usr/bin/python3", "bench/mesh_independence.py", *sys.argv[1:]])}


# ---------------------------------------------------------------- main
work = pathlib.Path(args.work or tempfile.mkdtemp(prefix="mesh_independence_"))
work.mkdir(parents=True, exist_ok=True)
data = root / "data/plate"
Vr, Fr = read_ply(data / "plate4SD.ply")

r = np.sqrt(0.69 / args.target)                     # maximal Poisson-disk density ~0.69 / r^2
for _ in range(6):                                  # tune r to the target count, same seed each time
    P = square_points(r, np.random.default_rng(args.seed))
    if abs(len(P) - args.target) <= 0.01 * args.target:
        break
    r *= np.sqrt(len(P) / args.target)
Fi = delaunay(P)
Vi = np.c_[P, np.zeros(len(P))]
write_ply(work / "irregular.ply", Vi, Fi)
meshes = {"regular": mesh_stats(Vr, Fr), "irregular": dict(mesh_stats(Vi, Fi), seed=args.seed, poisson_radius=r)}
assert meshes["irregular"]["normals_positive_z"] and abs(meshes["irregular"]["area"] - 1) < 1e-12
for name, m in meshes.items():
    print(f"{name}: {m['vertices']} vertices, {m['faces']} faces, angles {m['min_angle_deg']:.1f}..{m['max_angle_deg']:.1f} deg, "
          f"edges {m['edge_length_min']:.4f}..{m['edge_length_max']:.4f}", flush=True)
face, bary = locate(Vr, Fr, Vi)                      # irregular vertices in the regular flat mesh

paths, aligned = [], {}
for end in args.ends.split(","):
    axis = {"A": 0, "B": 1}[end]
    Er = read_ply(data / f"plate4SD_rolled{end}.ply")[0]
    deviation = np.abs(Er - roll(Vr, axis)).max()
    assert deviation < 1e-6, "the rolled state is not the cylinder map"
    write_ply(work / f"irregular_rolled{end}.ply", roll(Vi, axis), Fi)
    print(f"rolled{end}: plate4SD_rolled{end} is the cylinder map to {deviation:.1e}", flush=True)
    reg, Sr = solve(data / "plate4SD.ply", data / f"plate4SD_rolled{end}.ply", work / f"regular_{end}")
    irr, Si = solve(work / "irregular.ply", work / f"irregular_rolled{end}.ply", work / f"irregular_{end}")
    shells, aligned[end] = [], []
    for k, (R, X) in enumerate(zip(Sr, Si)):          # E does not see a rigid motion of one shell: align
        Y = (bary[:, :, None] * R[Fr[face]]).sum(1)    # regular shell k at the irregular vertices' flat points
        d0, d = np.linalg.norm(X - Y, axis=1), np.linalg.norm(align(X, Y) - Y, axis=1)
        aligned[end].append(align(X, Y))
        shells.append({"shell": k, "max_distance": d.max(), "rms_distance": np.sqrt((d ** 2).mean()),
                       "max_distance_unaligned": d0.max(), "rms_distance_unaligned": np.sqrt((d0 ** 2).mean())})
    rel = (irr["path_energy"] - reg["path_energy"]) / reg["path_energy"]
    rel1 = (irr["one_step_energy"] - reg["one_step_energy"]) / reg["one_step_energy"]
    paths.append({"end": end, "roll_axis": "xy"[1 - axis], "end_map_deviation": deviation, "regular": reg,
                  "irregular": irr, "relative_energy_difference": rel, "relative_one_step_difference": rel1,
                  "shells": shells})
    print(f"  E regular {reg['path_energy']:.6g}, irregular {irr['path_energy']:.6g}: {100 * rel:+.2f} % (one step: {100 * rel1:+.2f} %); "
          "shell distances max " + " ".join(f"{s['max_distance']:.1e}" for s in shells), flush=True)

# The rigid gauge: the first regular path again, through the cascade; same E, shells apart until aligned.
end = paths[0]["end"]
cas, rep = run(data / "plate4SD.ply", data / f"plate4SD_rolled{end}.ply", work / f"regular_{end}_cascade", args.steps,
               ["--levels", "auto"])
S2 = [read_ply(work / f"regular_{end}_cascade" / f) for f in rep["shells"]]
Sr = [read_ply(work / f"regular_{end}" / f) for f in rep["shells"]]
gauge = {"end": end, "cascade": cas, "relative_energy_difference":
         (cas["path_energy"] - paths[0]["regular"]["path_energy"]) / paths[0]["regular"]["path_energy"],
         "max_distance_unaligned": [np.linalg.norm(A[0] - B[0], axis=1).max() for A, B in zip(S2, Sr)],
         "max_distance_aligned": [np.linalg.norm(align(A[0], B[0]) - B[0], axis=1).max() for A, B in zip(S2, Sr)]}
print(f"gauge: regular_{end} through the cascade: {cas['status']}, E {gauge['relative_energy_difference']:+.1e} relative, "
      f"shells apart up to {max(gauge['max_distance_unaligned']):.1e}, aligned {max(gauge['max_distance_aligned']):.1e}")

result = {"stamp": stamp(), "paper": {"figure": 12, "relative_energy_difference": 0.18, "nodes": 1100, "eta": 0.001},
          "parameters": {k: getattr(args, k) for k in ["eta", "steps", "gtol", "backend", "threads", "seed", "target"]},
          "rolled_map": "analytic cylinder of circumference 1 (radius 1/(2 pi)) applied to the irregular vertices",
          "work_folder": str(work), "meshes": meshes, "paths": paths, "rigid_gauge_check": gauge}
out = pathlib.Path(args.out)
out.mkdir(parents=True, exist_ok=True)
json.dump(result, open(out / "mesh_independence.json", "w"), indent=1)
with open(out / "mesh_independence.csv", "w", newline="") as f:
    s = result["stamp"]
    f.write(f"# commit {s['commit']}, {s['date']}, {s['cores']} cores, {s['command']}\n")
    w = csv.writer(f)
    w.writerow(["end", "shell", "max_distance", "rms_distance", "max_distance_unaligned",
                "rms_distance_unaligned", "step_energy_regular", "step_energy_irregular",
                "path_energy_regular", "path_energy_irregular", "relative_energy_difference"])
    for p in paths:
        for sh in p["shells"]:
            k = sh["shell"]
            se = lambda m: f"{p[m]['step_energies'][k - 1]:.10g}" if k else ""   # step k: shell k-1 -> k
            w.writerow([p["end"], k, f"{sh['max_distance']:.4e}", f"{sh['rms_distance']:.4e}",
                        f"{sh['max_distance_unaligned']:.4e}", f"{sh['rms_distance_unaligned']:.4e}", se("regular"),
                        se("irregular"), f"{p['regular']['path_energy']:.10g}",
                        f"{p['irregular']['path_energy']:.10g}", f"{p['relative_energy_difference']:.5f}"])

# ---------------------------------------------------------------- chart
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt

K = args.steps
fig = plt.figure(figsize=(17, 10.5))
gs = fig.add_gridspec(2, 3, width_ratios=[1, 1.45, 1.45], height_ratios=[0.75, 1], hspace=0.25, wspace=0.28)
colors = {"regular": "tab:blue", "irregular": "tab:orange"}
for row, (name, V, F) in enumerate([("regular", Vr, Fr), ("irregular", Vi, Fi)]):
    ax = fig.add_subplot(gs[row, 0])
    ax.triplot(V[:, 0], V[:, 1], F, lw=0.3, color=colors[name])
    m = meshes[name]
    ax.set_title(f"{name} flat plate: {m['vertices']} vertices\n"
                 f"angles {m['min_angle_deg']:.1f}°–{m['max_angle_deg']:.1f}°", fontsize=11)
    ax.set_aspect("equal"); ax.set_xticks([0, 1]); ax.set_yticks([0, 1])
for col, p in enumerate(paths[:2]):                  # cross-sections: vertices seen along the roll axis
    ax = fig.add_subplot(gs[0, 1 + col])
    a = {"x": 0, "y": 1}["xy"[1 - ("xy".index(p["roll_axis"]))]]      # the coordinate that rolls up
    for k in range(K + 1):
        X = read_ply(work / f"regular_{p['end']}" / f"shell_{k:03d}.ply")[0]
        ax.scatter(X[:, a], X[:, 2], s=10, color=colors["regular"], rasterized=True)
        X = aligned[p["end"]][k]
        ax.scatter(X[:, a], X[:, 2], s=1.5, color=colors["irregular"], rasterized=True)
    for k in (0, K // 2, K):
        X = read_ply(work / f"regular_{p['end']}" / f"shell_{k:03d}.ply")[0]
        ax.annotate(f"shell {k}", (X[:, a].min(), X[np.argmin(X[:, a]), 2]), xytext=(-48, 6),
                    textcoords="offset points", fontsize=9, arrowprops={"arrowstyle": "-", "lw": 0.5})
    ax.set_aspect("equal"); ax.set_xlim(-0.12, 1.05); ax.set_ylim(-0.06, 0.36); ax.grid(alpha=0.3)
    ax.set_xlabel("xy"[a]); ax.set_ylabel("z")
    ax.set_title(f"rolled{p['end']}: shells 0–{K} seen along the roll axis ({p['roll_axis']})\n"
                 "blue regular, orange irregular (rigidly aligned)\n"
                 f"E regular {p['regular']['path_energy']:.5f} ({p['regular']['iterations']} it.), irregular "
                 f"{p['irregular']['path_energy']:.5f} ({p['irregular']['iterations']} it.): "
                 f"{100 * p['relative_energy_difference']:+.1f} %", fontsize=10)
ax = fig.add_subplot(gs[1, 1])
k = np.arange(K + 1)
wdt = 0.8 / len(paths)
for j, p in enumerate(paths):
    x = k + (j - (len(paths) - 1) / 2) * wdt
    ax.bar(x, [s["max_distance"] for s in p["shells"]], wdt * 0.95, color=f"C{2 + j}", label=f"rolled{p['end']}: largest")
    ax.plot(x, [s["rms_distance"] for s in p["shells"]], "o", ms=5, color="k" if j == 0 else "0.55",
            label=f"rolled{p['end']}: RMS")
floor = paths[0]["shells"][K]["max_distance"]
ax.axhline(floor, ls=":", color="k", lw=1)
ax.text(-0.4, floor * 1.12, f"shell {K}: the regular mesh's own interpolation error", fontsize=9)
ax.set_yscale("log"); ax.set_ylim(1e-5, 1e-2)
ax.set_xticks(k); ax.set_xlabel(f"shell k (0 flat: 0 to round-off, not drawn; {K} rolled)")
ax.set_ylabel("distance (plate size 1)")
ax.set_title("irregular shell k's vertices vs regular shell k at the same point\nof the flat plate, "
             "after the best rigid motion", fontsize=10)
ax.legend(fontsize=9, ncol=2, loc="upper left"); ax.grid(alpha=0.3, which="both")
ax = fig.add_subplot(gs[1, 2])
steps = np.arange(1, K + 1)
for j, p in enumerate(paths):
    for name, ls in (("regular", "-"), ("irregular", "--")):
        ax.plot(steps, 1e3 * np.array(p[name]["step_energies"]), ls, marker="o", ms=4, color=f"C{2 + j}",
                label=f"rolled{p['end']} {name}: E = {p[name]['path_energy']:.5f}")
ax.set_xlabel("step k (shell k−1 → k)"); ax.set_ylabel("step energy W[S(k−1), S(k)]  (×10⁻³)")
ax.set_title(f"step energies (η = {args.eta:g}, K = {K}; regular A and B coincide)\n"
             "the paper: regular and irregular path energies 18 % apart", fontsize=10)
ax.legend(fontsize=9, loc="center right"); ax.grid(alpha=0.3)
fig.suptitle("Mesh independence (the paper's Fig. 12): flat → rolled plate on a regular and an irregular mesh "
             f"(commit {result['stamp']['commit']})", fontsize=13)
for ext in ("png", "svg"):
    fig.savefig(out / f"mesh_independence.{ext}", dpi=110, bbox_inches="tight")
print(f"wrote {out}/mesh_independence.{{json,csv,png,svg}}; meshes and solves in {work}")
