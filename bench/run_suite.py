#!/usr/bin/python3
"""The benchmark suite in one command: runs the benchmarks within a printed
time budget, checks their output, and writes bench/RESULTS.md with its charts
(PNG and SVG) and raw data (CSV and JSON), every file stamped with the
commit, the machine (cores, BLAS) and the date.

    /usr/bin/python3 bench/run_suite.py [--quick] [--build-dir build] [--out DIR] [--report FILE]
                                        [--threads N] [--only NAME,...] [--scenes NAME,...] [--plan]

Full mode (the default) writes bench/RESULTS.md and bench/results/suite/ and
plans at most 45 minutes on a 2-core machine (each run gets a time budget,
passed to it as --max-time or a cap; the plan is printed first, --plan
prints only it); --quick (the finger at K = 4, newton and lbfgs, small
icospheres, Table 2 on 162 vertices, Fig. 12 with K = 2; at most 3 minutes)
writes into BUILD/suite-quick/ and is what CI runs (the CTest test
bench_suite_quick, label suite) so that the driver cannot rot: it asserts
nothing about times, but exits with status 1 when a benchmark fails to run
(non-zero exit, no output, far over its budget), writes malformed output or
misses the concentric optimum of Table 2. Bad options: one line, exit
status 1.

The sections: work-precision diagrams, iteration counts, Table 2, mesh
independence (Fig. 12), scaling, the stability matrix (embedded from its own
committed run, which is longer than this suite's plan) and the paper's
criterion against a tight one. Adding a benchmark: subclass Benchmark below
with
  plan(ctx)      -> the Runs (command line, time budget, the file it must
                    write) in the order they run,
  collect(ctx)   -> reads and checks their output (raise Malformed), writes
                    the raw data (ctx.write_json / ctx.write_csv stamp it);
                    what it returns is also in ctx.collected[name],
  sections(ctx, data) -> [(title, markdown)] for RESULTS.md (charts by
                    ctx.save_figure),
and append an instance to BENCHMARKS: RESULTS.md holds the sections of the
benchmarks in that list, in its order, and nothing for those not in it.
"""

import argparse
import datetime
import json
import math
import os
import platform
import subprocess
import sys
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402
import numpy as np  # noqa: E402

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PLANNED_FULL_SECONDS = 45 * 60
PLANNED_QUICK_SECONDS = 3 * 60


class Malformed(Exception):
    """A benchmark's output is missing or not what it should be."""


class Run:
    """One process of a benchmark: its command, the time budget it is given
    (passed to it as --max-time or a cap) and the allowance for what the
    budget does not cover (start-up, decimation, the end-point check)."""

    def __init__(self, name, command, budget, allowance, output):
        self.name, self.command, self.budget, self.allowance = name, command, budget, allowance
        self.output = output  # the file it must write (removed before it runs: no stale result counts)
        self.seconds = None
        self.error = None

    @property
    def planned(self):
        return self.budget + self.allowance


class Context:
    """What the benchmarks share: the mode, the folders, the executables and
    the stamp that every result file carries."""

    def __init__(self, args):
        self.quick = args.quick
        self.build = os.path.abspath(args.build_dir)
        default_out = (os.path.join(self.build, "suite-quick") if args.quick
                       else os.path.join(REPO, "bench", "results", "suite"))
        self.out = os.path.abspath(args.out or default_out)
        self.report = os.path.abspath(args.report or (os.path.join(self.out, "RESULTS.md") if args.quick
                                                      else os.path.join(REPO, "bench", "RESULTS.md")))
        self.work = os.path.join(self.build, "suite-work-quick" if args.quick else "suite-work")
        self.runs_dir = os.path.join(self.out, "runs")
        self.logs = os.path.join(self.out, "logs")
        self.threads = args.threads
        self.scenes = args.scenes.split(",") if args.scenes else None
        self.failures = []  # runs that failed, output that is malformed
        self.collected = {}  # benchmark name -> what its collect() returned (later sections may use it)
        self.command_line = "/usr/bin/python3 bench/run_suite.py " + " ".join(sys.argv[1:])
        self.stamp = machine_stamp(self.build, self.threads, "quick" if self.quick else "full")

    def shared_machine(self):
        """Whether the load at the start says that something else was running."""
        return self.stamp["load_average_start"] > 0.5 * (self.stamp["cores"] or 1)

    def make_folders(self):
        for folder in (self.out, self.work, self.runs_dir, self.logs):
            os.makedirs(folder, exist_ok=True)

    def exe(self, name):
        path = os.path.join(self.build, "bench", name)
        if not os.access(path, os.X_OK):
            raise Malformed(f"{path} is missing: build it first (cmake --build {self.build} --target {name})")
        return path

    def rel(self, path):
        """A path as RESULTS.md links it."""
        return os.path.relpath(path, os.path.dirname(self.report))

    def write_json(self, name, payload):
        path = os.path.join(self.out, name)
        with open(path, "w") as f:
            json.dump({"stamp": self.stamp, **payload}, f, indent=1, allow_nan=False)
            f.write("\n")
        return path

    def write_csv(self, name, header, rows):
        path = os.path.join(self.out, name)
        with open(path, "w") as f:
            f.write("# " + stamp_line(self.stamp) + "\n")
            f.write(",".join(header) + "\n")
            for row in rows:
                f.write(",".join(csv_field(v) for v in row) + "\n")
        return path

    def load_run(self, name):
        """A benchmark's own output file (a record or a list of records), which gets the stamp on disk."""
        path = os.path.join(self.runs_dir, name)
        loaded = load_json(path)
        stamped = [dict(r, stamp=self.stamp) if isinstance(r, dict) else r
                   for r in (loaded if isinstance(loaded, list) else [loaded])]
        with open(path, "w") as f:
            json.dump(stamped if isinstance(loaded, list) else stamped[0], f, indent=1)
            f.write("\n")
        return loaded

    def save_figure(self, fig, stem):
        fig.text(0.005, 0.0, stamp_line(self.stamp), fontsize=7, color="0.4", va="top")
        paths = []
        for ext in ("png", "svg"):
            path = os.path.join(self.out, f"{stem}.{ext}")
            fig.savefig(path, dpi=110, bbox_inches="tight", metadata=None if ext == "png" else {"Date": None})
            paths.append(path)
        plt.close(fig)
        return paths


def csv_field(value):
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    text = str(value)
    return '"' + text.replace('"', '""') + '"' if ("," in text or '"' in text) else text


def command_output(command, cwd=REPO):
    try:
        return subprocess.run(command, cwd=cwd, capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return ""


def machine_stamp(build, threads, mode):
    cpu = ""
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next((line.split(":", 1)[1].strip() for line in f if line.startswith("model name")), "")
    except OSError:
        pass
    blas_configured = ""
    try:
        with open(os.path.join(build, "include", "shellnewton", "config.h")) as f:
            for line in f:
                if "SHELLNEWTON_BLAS_LIBRARY" in line and '"' in line:
                    blas_configured = line.split('"')[1]
    except OSError:
        pass
    dirty = command_output(["git", "status", "--porcelain", "--untracked-files=no"])
    return {
        "commit": command_output(["git", "rev-parse", "HEAD"]) + ("-dirty" if dirty else ""),
        "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        "host": platform.node(),
        "cpu": cpu,
        "cores": os.cpu_count(),
        "blas": os.path.realpath(blas_configured) if blas_configured else "unknown",
        "threads": threads,
        "load_average_start": round(os.getloadavg()[0], 2),
        "mode": mode,
    }


def stamp_line(stamp):
    return (f"commit {stamp['commit']}, {stamp['date']}, {stamp['cores']} cores ({stamp['cpu']}), "
            f"BLAS {stamp['blas']}, threads per solve {stamp['threads']}, {stamp['mode']} mode, "
            f"load average at start {stamp['load_average_start']}")


def load_json(path):
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError) as e:
        raise Malformed(f"{path}: {e}") from None


def require(record, keys, where):
    for key, kind in keys.items():
        if key not in record:
            raise Malformed(f"{where}: no '{key}'")
        value = record[key]
        if kind is float and not (isinstance(value, (int, float)) and math.isfinite(value)):
            raise Malformed(f"{where}: '{key}' = {value!r} is not a finite number")
        if kind is int and not isinstance(value, int):
            raise Malformed(f"{where}: '{key}' = {value!r} is not an integer")
        if kind in (str, list, dict) and not isinstance(value, kind):
            raise Malformed(f"{where}: '{key}' = {value!r} is not a {kind.__name__}")


def fmt(value, digits=3):
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "n/a"
    if isinstance(value, int):
        return f"{value:,}".replace(",", " ")
    if value == 0:
        return "0"
    if 1e3 <= abs(value) < 1e6:
        return f"{value:.0f}"
    if abs(value) >= 1e6 or abs(value) < 1e-2:
        return f"{value:.{digits - 1}e}"
    return f"{value:.{digits}g}"


def table(header, rows):
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


class Benchmark:
    name = ""

    def plan(self, ctx):
        raise NotImplementedError

    def collect(self, ctx):
        raise NotImplementedError

    def sections(self, ctx, data):
        raise NotImplementedError


# ---------------------------------------------------------------------------
# 1-2. Work-precision diagrams and iteration counts (bench_work_precision)

BACKENDS = ["newton", "newton-cg", "ipopt", "kinsol", "dfp", "lbfgs"]
# Those that do not factorise the whole path Hessian: the 10 242-vertex
# sphere's (215 000 unknowns) would take several GB (docs/memory.md).
NO_PATH_FACTOR = ["newton-cg", "dfp", "lbfgs"]


class Scene:
    def __init__(self, path, backends, reference, reference_budget, budget, allowance, steps=0,
                 second_order_check=True):
        self.path, self.backends, self.reference = path, backends, reference
        self.reference_budget, self.budget, self.allowance = reference_budget, budget, allowance
        self.steps = steps  # 0: the scene's K
        # False for huge paths: the check at a converged end point factorises
        # the whole path's Hessian (the sphere: minutes and GB), status stationary.
        self.second_order_check = second_order_check


# The reference's backend, its time budget, each method run's budget and the
# allowance for what a budget does not cover (decimation, the last
# iteration, the end-point check), in seconds.
SCENES = {
    "hemisphere": Scene("scenes/hemisphere.toml", BACKENDS, "newton", 30, 8, 8),
    "plate": Scene("scenes/plate.toml", BACKENDS, "newton", 60, 12, 8),  # newton: 42 iterations, 20 s
    "finger": Scene("scenes/finger.toml", BACKENDS, "newton", 45, 18, 8),
    "cactus": Scene("scenes/cactus.toml", BACKENDS, "newton", 60, 22, 15),  # newton: floor at 19 s
    "sphere": Scene("scenes/sphere.toml", NO_PATH_FACTOR, "newton-cg", 60, 30, 15, second_order_check=False),
}
# The finger at K = 4: small, and --levels auto makes two levels of it.
QUICK_SCENES = {"finger": Scene("scenes/finger.toml", ["newton", "lbfgs"], "newton", 15, 8, 8, steps=4)}
LEVELS = ["1", "auto"]
# Method runs go past the paper's criterion to show the convergence: to this
# fraction of it (the budget usually ends the gradient-only runs first).
PAST_CRITERION = 1e-3
COLORS = {"newton": "C0", "newton-cg": "C1", "ipopt": "C2", "kinsol": "C3", "dfp": "C4", "lbfgs": "C5"}
# The paper's Table 1: average time of one quasi-Newton (DFP) iteration, the K
# steps in parallel on K processors at 2.2 GHz: nodes M, figure, seconds.
PAPER_TABLE1 = [(2000, "Fig. 6", 0.25), (5500, "Fig. 9", 1.5), (13000, "Fig. 4", 2.0), (40000, "Fig. 13", 5.0)]
FLOOR = 1e-17  # errors are drawn from here up (an exact 0 has no logarithm)


def run_label(backend, levels):
    return backend + ("" if levels == "1" else f", cascade ({levels})")


class WorkPrecision(Benchmark):
    name = "work_precision"

    def scenes(self, ctx):
        scenes = QUICK_SCENES if ctx.quick else SCENES
        return {name: scene for name, scene in scenes.items() if not ctx.scenes or name in ctx.scenes}

    def reference_dir(self, ctx, scene):
        return os.path.join(ctx.work, f"reference_{scene}")

    def plan(self, ctx):
        exe = ctx.exe("bench_work_precision")
        runs = []
        for name, scene in self.scenes(ctx).items():
            common = ["--scene", os.path.join(REPO, scene.path), "--steps", str(scene.steps),
                      "--second-order-check", "1" if scene.second_order_check else "0",
                      "--threads", str(ctx.threads), "--out", ctx.runs_dir]
            # The reference: newton (or newton-cg) with no tolerance, so that it
            # ends at the round-off floor (line search or stall rule) or at the budget.
            runs.append(Run(f"reference {name}", [exe, *common, "--backend", scene.reference, "--gtol", "0",
                                                  "--max-time", str(scene.reference_budget),
                                                  "--name", f"reference_{name}",
                                                  "--write-path", self.reference_dir(ctx, name)],
                            scene.reference_budget, 2 * scene.allowance,
                            os.path.join(ctx.runs_dir, f"reference_{name}.json")))
            for backend in scene.backends:
                for levels in LEVELS:
                    runs.append(Run(f"{name} {run_label(backend, levels)}",
                                    [exe, *common, "--backend", backend, "--levels", levels,
                                     "--paper-factor", str(PAST_CRITERION), "--max-time", str(scene.budget),
                                     "--reference", self.reference_dir(ctx, name),
                                     "--name", f"wp_{name}_{backend}_{levels}"], scene.budget, scene.allowance,
                                    os.path.join(ctx.runs_dir, f"wp_{name}_{backend}_{levels}.json")))
        return runs

    def check(self, record, where, with_reference):
        require(record, {"status": str, "path_energy": float, "gradient_norm": float, "wall_seconds": float,
                         "paper_gradient_tolerance": float, "vertices": int, "steps": int, "history": list,
                         "totals": dict, "finest_iterations": int}, where)
        if not record["history"]:
            raise Malformed(f"{where}: empty history")
        last = -1.0
        for point in record["history"]:
            require(point, {"seconds": float, "path_energy": float, "gradient_norm": float}, where + " history")
            if point["seconds"] < last:
                raise Malformed(f"{where}: history times decrease")
            last = point["seconds"]
            if with_reference and point["finest"]:
                require(point, {"energy_error": float, "vertex_error": float}, where + " history")
        require(record, {"final_steps": int}, where)
        if with_reference and record["final_steps"] == record["steps"]:  # else the budget ended temporal refinement
            require(record, {"energy_error": float, "vertex_error": float}, where)

    def collect(self, ctx):
        # A run that failed or wrote malformed output is a failure of the
        # suite; the others still make their rows and lines.
        data = {"references": {}, "runs": []}
        for scene, settings in self.scenes(ctx).items():
            try:
                ref = ctx.load_run(f"reference_{scene}.json")
                self.check(ref, f"reference {scene}", False)
            except Malformed as e:
                ctx.failures.append(f"reference {scene}: malformed output: {e}")
                continue
            data["references"][scene] = ref
            for backend in settings.backends:
                for levels in LEVELS:
                    where = f"{scene} {run_label(backend, levels)}"
                    try:
                        record = ctx.load_run(f"wp_{scene}_{backend}_{levels}.json")
                        self.check(record, where, True)
                    except Malformed as e:
                        ctx.failures.append(f"{where}: malformed output: {e}")
                        continue
                    record["scene_name"] = scene
                    data["runs"].append(record)
        ctx.write_json("work_precision.json", data)
        ctx.write_csv("work_precision.csv",
                      ["scene", "backend", "levels", "seconds", "finest_level", "iteration", "path_energy",
                       "gradient_norm", "energy_error", "vertex_error"],
                      [[r["scene_name"], r["backend"], r["levels_asked"], p["seconds"], p["finest"], p["iteration"],
                        p["path_energy"], p["gradient_norm"], p.get("energy_error"), p.get("vertex_error")]
                       for r in data["runs"] for p in r["history"]])
        ctx.write_csv("iterations.csv",
                      ["scene", "backend", "levels", "status", "finest_iterations", "iterations",
                       "energy_evaluations", "gradient_evaluations", "hessian_evaluations", "linear_solves",
                       "factorizations", "krylov_iterations", "wall_seconds", "seconds_per_iteration",
                       "paper_criterion_seconds", "path_energy", "gradient_norm", "energy_error", "vertex_error"],
                      [[r["scene_name"], r["backend"], r["levels_asked"], self.status(r), r["finest_iterations"],
                        r["totals"]["iterations"], r["totals"]["energy_evaluations"],
                        r["totals"]["gradient_evaluations"], r["totals"]["hessian_evaluations"],
                        r["totals"]["linear_solves"], r["totals"]["factorizations"],
                        r["totals"]["krylov_iterations"], r["wall_seconds"], r["seconds_per_iteration"],
                        r["paper_criterion_seconds"], r["path_energy"], r["gradient_norm"], r["energy_error"],
                        r["vertex_error"]] for r in data["runs"]])
        return data

    @staticmethod
    def label(record):
        levels = record["levels_asked"]
        n = record["levels"]
        plural = "s" if n != 1 else ""
        return run_label(record["backend"], levels + (f": {n} level{plural}" if levels == "auto" else ""))

    @staticmethod
    def status(record):
        status = "budget" if record.get("stopped_by_budget") else record["status"]
        if record.get("final_steps", record["steps"]) != record["steps"]:
            status += f" (in temporal refinement, K = {record['final_steps']})"
        return status

    def chart(self, ctx, scene, ref, runs):
        fig, axes = plt.subplots(1, 3, figsize=(17, 5.2), constrained_layout=True)
        titles = ["relative error of E: |E − E*| / |E*|",
                  "largest vertex distance to the reference / shell size",
                  "‖∇E‖ (2-norm over the free unknowns)"]
        keys = ["energy_error", "vertex_error", "gradient_norm"]
        for r in runs:
            points = [p for p in r["history"] if p["finest"]]
            style = dict(color=COLORS.get(r["backend"], "k"), linestyle="-" if r["levels_asked"] == "1" else "--",
                         linewidth=1.4, marker="." if len(points) < 60 else None, markersize=4,
                         label=self.label(r))
            if not points:
                axes[2].plot([], [], **{**style, "label": style["label"] + ": no finest-level iterate"})
                continue
            t = np.array([max(p["seconds"], 1e-3) for p in points])
            for ax, key in zip(axes, keys):
                y = np.maximum(np.array([p[key] for p in points], dtype=float), FLOOR)
                ax.loglog(t, y, **style)
                crossing = next((i for i, p in enumerate(points)
                                 if p["gradient_norm"] < r["paper_gradient_tolerance"]), None)
                if crossing is not None:
                    ax.plot(t[crossing], y[crossing], marker="o", markersize=7, markerfacecolor="none",
                            color=style["color"])
        axes[2].axhline(ref["paper_gradient_tolerance"], color="k", linestyle=":", linewidth=1.2,
                        label="paper's criterion ‖∇E‖² = 1e-8·K·n")
        for ax, title in zip(axes, titles):
            ax.xaxis.set_major_locator(matplotlib.ticker.LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
            ax.xaxis.set_major_formatter(matplotlib.ticker.FormatStrFormatter("%g"))
            ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
            ax.set_title(title, fontsize=10)
            ax.set_xlabel("wall time since the start of the run [s]")
            ax.grid(True, which="major", alpha=0.3)
        axes[0].set_ylabel("error (circles: the paper's criterion met)")
        axes[2].legend(fontsize=7.5, loc="upper left", bbox_to_anchor=(1.02, 1.0))
        shared = "shared machine: " if ctx.shared_machine() else ""
        fig.suptitle(f"{scene}: {ref['vertices']} vertices, K = {ref['steps']}, "
                     f"E* = {ref['path_energy']:.10g} ({shared}{ctx.stamp['threads']} thread(s), "
                     f"load {ctx.stamp['load_average_start']} at start)", fontsize=11)
        return ctx.save_figure(fig, f"work_precision_{scene}")

    def sections(self, ctx, data):
        refs, runs = data["references"], data["runs"]
        wp = [
            "Every method starts from the linear interpolation (the cascade: from its coarsest level) and runs "
            f"towards {PAST_CRITERION:g} × the paper's criterion within its time budget; the clock includes "
            "decimation, prolongation and temporal refinement, and the errors are measured on the finest level "
            "only, from the iterates themselves (`SolverOptions::iterate_observer`), against a reference "
            "minimum of the same scene and K, solved once with no tolerance until round-off stops it. "
            "Energy error |E − E*| / |E*|; vertex error: the largest distance of a vertex of any shell from the "
            "reference, over the bounding-box diagonal of the start shell. Solid: single level; dashed: the "
            "cascade (`--levels auto`); circles: the first iterate meeting the paper's criterion "
            "‖∇E‖² < 1e-8·K·n (dotted line).",
            "",
            table(["scene", "vertices", "K", "methods", "reference backend", "status", "iterations", "E*",
                   "‖∇E*‖", "paper's tolerance", "wall s"],
                  [[s, r["vertices"], r["steps"], ", ".join(self.scenes(ctx)[s].backends), r["backend"],
                    self.status(r), r["finest_iterations"], f"{r['path_energy']:.12g}", fmt(r["gradient_norm"]),
                    fmt(r["paper_gradient_tolerance"]), fmt(r["wall_seconds"])] for s, r in refs.items()]),
            "",
        ]
        if any(self.scenes(ctx)[s].backends != BACKENDS for s in refs):
            wp += ["Where a scene has fewer methods: newton, ipopt and kinsol factorise the Hessian of the whole "
                   "path, which for the sphere would take several GB (docs/memory.md).", ""]
        unchecked = [s for s in refs if not self.scenes(ctx)[s].second_order_check]
        if unchecked:
            wp += [f"The runs on {', '.join(unchecked)} skip the second-order check at the end "
                   "(`--no-second-order-check`: it factorises the whole path's Hessian), so a run that meets its "
                   "tolerance ends `stationary`.", ""]
        for s, r in refs.items():
            if r.get("stopped_by_budget") or r["gradient_norm"] > PAST_CRITERION * r["paper_gradient_tolerance"]:
                wp += [f"**The reference of {s} is not at the round-off floor** ({self.status(r)}, ‖∇E*‖ = "
                       f"{fmt(r['gradient_norm'])}): errors below its own distance to the minimum mean nothing, "
                       "and a method may end below E*.", ""]
        for scene, ref in refs.items():
            png, _ = self.chart(ctx, scene, ref, [r for r in runs if r["scene_name"] == scene])
            wp += [f"![work-precision diagram, {scene}]({ctx.rel(png)})", ""]

        counts = [
            "Counts summed over the level solves of a run (temporal refinement's two-step problems not "
            "included); iterations: on the finest level (all levels); s/iteration: the finest level's solver "
            "time (without the end point's second-order check) over its iterations; errors at the end of the run, as in section 1. Status `budget`: the "
            "time budget ended the run. Wall times are from the machine in the stamp above.",
            "",
        ]
        for scene, ref in refs.items():
            rows = []
            for r in [r for r in runs if r["scene_name"] == scene]:
                t = r["totals"]
                rows.append([self.label(r), self.status(r),
                             f"{r['finest_iterations']} ({t['iterations']})", t["energy_evaluations"],
                             t["gradient_evaluations"], t["hessian_evaluations"], t["linear_solves"],
                             t["factorizations"], t["krylov_iterations"], fmt(r["wall_seconds"]),
                             fmt(r["paper_criterion_seconds"]) if r["paper_criterion_seconds"] >= 0 else "not met",
                             fmt(r["seconds_per_iteration"]) if r["finest_iterations"] > 0 else "n/a",
                             f"{r['path_energy']:.10g}", fmt(r["gradient_norm"]),
                             fmt(r["energy_error"]), fmt(r["vertex_error"])])
            m, fig_name, paper_seconds = min(PAPER_TABLE1, key=lambda row: abs(math.log(row[0] / ref["vertices"])))
            ours = {r["backend"]: r["seconds_per_iteration"] for r in runs
                    if r["scene_name"] == scene and r["levels_asked"] == "1" and r["backend"] in ("dfp", "lbfgs")}
            counts += [
                f"**{scene}** ({ref['vertices']} vertices, K = {ref['steps']}, paper's tolerance "
                f"{fmt(ref['paper_gradient_tolerance'])})",
                "",
                table(["method", "status", "iterations", "E evals", "∇E evals", "Hessians", "linear solves",
                       "factorisations", "Krylov its", "wall s", "s to paper's criterion", "s/iteration", "E",
                       "‖∇E‖", "E error", "vertex error"], rows),
                "",
                f"The paper's Table 1, nearest size: {m} nodes ({fig_name}), {paper_seconds} s per DFP iteration "
                "(K steps in parallel on K processors at 2.2 GHz); here, single level: "
                + (", ".join(f"{b} {fmt(s)} s" for b, s in ours.items()) or "no quasi-Newton run in this mode")
                + f" per iteration on {ctx.stamp['threads']} thread(s).",
                "",
            ]
        return [("Work-precision diagrams", "\n".join(wp)), ("Iteration counts", "\n".join(counts))]


# ---------------------------------------------------------------------------
# 3. Accuracy against the paper: Table 2 (bench_table2) and mesh independence
# (mesh_independence.py, the paper's Fig. 12)

# A solve of the sphere path must match the concentric optimum to this
# (docs/accuracy.md: the optimum lies 1e-11 to 2e-10 below it on these meshes).
CONCENTRIC_MATCH = 1e-8


class Table2(Benchmark):
    """The paper's Table 2 on two sphere resolutions (quick: the 162-vertex
    sphere, K + 1 <= 3), by newton-cg without the end point's inertia check:
    the independent concentric optimum is the check here (bench/concentric.h)."""
    name = "table2"

    def plan(self, ctx):
        command = [ctx.exe("bench_table2"), "--backend", "newton-cg", "--second-order-check", "0",
                   "--threads", str(ctx.threads), "--out", ctx.runs_dir, "--name", "table2"]
        if ctx.quick:
            command += ["--quick", "1"]
        # bench_table2 has no time budget of its own: the suite's limit (twice the plan) stops it.
        budget, allowance = (5, 5) if ctx.quick else (120, 30)
        return [Run("table2", command, budget, allowance, os.path.join(ctx.runs_dir, "table2.json"))]

    def collect(self, ctx):
        data = ctx.load_run("table2.json")
        require(data, {"cases": list, "extrapolation": list, "settings": dict}, "table2")
        if not data["cases"]:
            raise Malformed("table2: no cases")
        for c in data["cases"]:
            require(c, {"mesh": str, "vertices": int, "steps": int, "direction": str, "paper": float,
                        "solve_vs_concentric": float, "solve_vs_paper": float}, "table2 case")
            require(c["solve"], {"path_energy": float, "status": str}, "table2 case solve")
            require(c["concentric"], {"path_energy": float}, "table2 case concentric")
            if c["steps"] > 1 and abs(c["solve_vs_concentric"]) > CONCENTRIC_MATCH:
                ctx.failures.append(f"table2: {c['mesh']} K = {c['steps']} {c['direction']}: the solve is "
                                    f"{c['solve_vs_concentric']:+.2e} from the concentric optimum")
        ctx.write_csv("table2.csv",
                      ["mesh", "vertices", "steps", "direction", "paper", "concentric_energy", "solved_energy",
                       "status", "iterations", "solve_vs_concentric", "solve_vs_paper",
                       "max_distance_from_concentric_aligned", "paper_criterion_vs_tight",
                       "paper_criterion_max_distance_aligned"],
                      [[c["mesh"], c["vertices"], c["steps"], c["direction"], c["paper"],
                        c["concentric"]["path_energy"], c["solve"]["path_energy"], c["solve"]["status"],
                        c["solve"]["iterations"], c["solve_vs_concentric"], c["solve_vs_paper"],
                        c.get("max_distance_from_concentric_aligned"), c.get("paper_criterion_vs_tight"),
                        c.get("paper_criterion_max_distance_aligned")] for c in data["cases"]])
        return data

    def sections(self, ctx, data):
        import plot_table2
        s = data["settings"]
        png, _ = ctx.save_figure(plot_table2.figure([data]), "table2")
        rows = [[f"{c['mesh']} ({c['vertices']})", c["steps"] + 1, c["direction"], f"{c['paper']:.4f}",
                 f"{c['solve']['path_energy']:.10f}", f"{c['concentric']['path_energy']:.10f}",
                 f"{c['solve_vs_concentric']:+.1e}", fmt(c.get("max_distance_from_concentric_aligned")),
                 f"{c['solve_vs_paper']:+.1e}", c["solve"]["status"], c["solve"]["iterations"]]
                for c in data["cases"]]
        fits = [[f["mesh"], f["direction"],
                 f"{f['solved']['path_energy']:.8f} ± {fmt(f['solved']['error'])}" if f["solved"]["valid"] else "n/a",
                 f"{f['solved']['order']:.2f}" if f["solved"]["valid"] else "n/a",
                 f"{f['concentric']['path_energy']:.8f}" if f["concentric"].get("valid") else "n/a"]
                for f in data["extrapolation"]]
        worst = max((abs(c["solve_vs_concentric"]) for c in data["cases"] if c["steps"] > 1), default=0.0)
        paper_gaps = {}
        for c in data["cases"]:
            paper_gaps.setdefault(c["vertices"], []).append(abs(c["solve_vs_paper"]))
        text = [
            "The paper's Table 2: discrete geodesics between concentric spheres of radius 2 and 1, both directions, "
            f"λ = μ = {s['lambda']:g}, η = {s['eta']:g}, K + 1 = {s['shells']} shells, {s['backend']} from the "
            f"linear interpolation to ‖∇E‖ ≤ {s['gtol']:g} (`bench_table2`). The independent reference: the best "
            "path of concentric spheres, a minimisation over the K − 1 radii (bench/concentric.h); the optimum "
            "itself lies a little below it, because a triangulated sphere is not exactly symmetric "
            "(docs/accuracy.md). The solves must match it to "
            f"{CONCENTRIC_MATCH:g} relative (the suite fails otherwise): here at most {worst:.1e}. The paper's "
            "own values are for its own meshes; ours differ from them by "
            + ", ".join(f"{fmt(min(d))} to {fmt(max(d))} ({n} vertices)" for n, d in paper_gaps.items())
            + " relative. Distance: the largest vertex distance from the concentric shells after the best rigid "
            "motion, relative to the radius. K → ∞: E_K ≈ E_∞ + c·K^−p through the last three K.",
            "",
            table(["mesh (vertices)", "K + 1", "r", "paper", "E solved", "E concentric", "solved vs concentric",
                   "distance", "solved vs paper", "status", "iterations"], rows),
            "",
            table(["mesh", "r", "E_∞ (solved)", "order p", "E_∞ (concentric)"], fits),
            "",
            f"![Table 2]({ctx.rel(png)})",
        ]
        return [("Accuracy against the paper: Table 2", "\n".join(text))]


class MeshIndependence(Benchmark):
    """The paper's Fig. 12: the flat -> rolled plate on a regular and on an
    irregular triangulation (bench/mesh_independence.py)."""
    name = "mesh_independence"

    def out(self, ctx):
        return os.path.join(ctx.runs_dir, "mesh_independence")

    def plan(self, ctx):
        command = ["/usr/bin/python3", os.path.join(REPO, "bench", "mesh_independence.py"), "--build", ctx.build,
                   "--threads", str(ctx.threads), "--out", self.out(ctx),
                   "--work", os.path.join(ctx.work, "mesh_independence")] + (["--quick"] if ctx.quick else [])
        budget, allowance = (15, 5) if ctx.quick else (180, 20)
        return [Run("mesh independence", command, budget, allowance, os.path.join(self.out(ctx), "mesh_independence.json"))]

    def collect(self, ctx):
        data = load_json(os.path.join(self.out(ctx), "mesh_independence.json"))
        require(data, {"paths": list, "parameters": dict, "meshes": dict}, "mesh independence")
        if not data["paths"]:
            raise Malformed("mesh independence: no paths")
        for p in data["paths"]:
            require(p, {"end": str, "relative_energy_difference": float, "shells": list}, "mesh independence path")
            for name in ("regular", "irregular"):
                require(p[name], {"path_energy": float, "status": str, "one_step_energy": float},
                        f"mesh independence {name}")
        ctx.write_csv("mesh_independence.csv",
                      ["end", "mesh", "vertices", "status", "iterations", "path_energy", "one_step_energy",
                       "relative_energy_difference", "max_shell_distance_aligned"],
                      [[p["end"], name, data["meshes"][name]["vertices"], p[name]["status"], p[name]["iterations"],
                        p[name]["path_energy"], p[name]["one_step_energy"], p["relative_energy_difference"],
                        self.interior_distance(p)] for p in data["paths"] for name in ("regular", "irregular")])
        return data

    @staticmethod
    def interior_distance(path):
        """The largest aligned distance over the interior shells (shell K is the end meshes' own difference)."""
        return max((s["max_distance"] for s in path["shells"][1:-1]), default=None)

    def sections(self, ctx, data):
        m, prm = data["meshes"], data["parameters"]
        rows = []
        for p in data["paths"]:
            one_step = p["irregular"]["one_step_energy"] / p["regular"]["one_step_energy"] - 1
            rows.append([f"rolled{p['end']}",
                         f"{p['regular']['path_energy']:.8f} ({p['regular']['status']}, {p['regular']['iterations']})",
                         f"{p['irregular']['path_energy']:.8f} ({p['irregular']['status']}, "
                         f"{p['irregular']['iterations']})",
                         f"{100 * p['relative_energy_difference']:+.1f} %", f"{100 * one_step:+.1f} %",
                         fmt(self.interior_distance(p)), fmt(p["shells"][-1]["max_distance"])])
        png = os.path.join(self.out(ctx), "mesh_independence.png")
        text = [
            f"The paper's Fig. 12: the flat plate rolled into a cylinder on a regular ({m['regular']['vertices']} "
            f"vertices, angles {m['regular']['min_angle_deg']:.0f}°–{m['regular']['max_angle_deg']:.0f}°) and "
            f"an irregular triangulation ({m['irregular']['vertices']} vertices, Poisson-disk sampling and "
            f"Delaunay, angles {m['irregular']['min_angle_deg']:.0f}°–{m['irregular']['max_angle_deg']:.0f}°) "
            "whose rolled state is the same analytic cylinder map; "
            f"η = {prm['eta']:g}, K = {prm['steps']}, {prm['backend']} to ‖∇E‖ ≤ {prm['gtol']:g} "
            "(bench/mesh_independence.py). The paper found the two path energies 18 % apart and the shapes alike. "
            "Shell distance: irregular shell k's vertices against regular shell k at the same point of the flat "
            "plate, after the best rigid motion, relative to the plate's size 1; the end shell's distance is the "
            "regular mesh's own chord error, the floor of the measure. Cells: E (status, iterations).",
            "",
            table(["end", "E regular", "E irregular", "difference", "one step W[flat, rolled]",
                   "largest interior shell distance", "end shell (floor)"], rows),
            "",
            f"![mesh independence]({ctx.rel(png)})",
        ]
        return [("Accuracy against the paper: mesh independence (Fig. 12)", "\n".join(text))]


# ---------------------------------------------------------------------------
# 5. Stability: the committed stability matrix (bench/stability_matrix.py),
# embedded, not rerun: its 756 cells take about 18 minutes, more than this
# suite's plan has left (docs/stability.md).

STABILITY_MATRIX = os.path.join(REPO, "bench", "results", "stability_matrix", "stability_matrix.json")


class Stability(Benchmark):
    name = "stability"

    def plan(self, ctx):
        return []

    def collect(self, ctx):
        data = load_json(STABILITY_MATRIX)
        require(data, {"stamp": dict, "cells": list}, STABILITY_MATRIX)
        for cell in data["cells"]:
            require(cell, {"scene": str, "size": str, "eta": str, "backend": str}, STABILITY_MATRIX + " cell")
        return data

    def sections(self, ctx, data):
        import stability_matrix as sm
        cells, stamp = data["cells"], data["stamp"]
        backends = [b for b in BACKENDS if any(c["backend"] == b for c in cells)]
        counts = {b: [0] * len(sm.CATEGORIES) for b in backends}
        for c in cells:
            counts[c["backend"]][sm.category(c)] += 1
        fig, ax = plt.subplots(figsize=(9, 4.2), constrained_layout=True)
        left = np.zeros(len(backends))
        for k, (label, colour) in enumerate(sm.CATEGORIES):
            widths = np.array([counts[b][k] for b in backends], float)
            ax.barh(backends, widths, left=left, color=colour, label=label, edgecolor="white", linewidth=0.5)
            left += widths
        ax.invert_yaxis()
        ax.set_xlabel("cells (scene × deformation size × η)")
        ax.set_title(f"Stability matrix: where each solve ends (K = {stamp['steps']}, --gtol {stamp['gtol']}, "
                     f"caps {stamp['max_time']} s / {stamp['max_iter']} iterations; matrix of commit "
                     f"{stamp['commit']})", fontsize=9)
        ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
        png, _ = ctx.save_figure(fig, "stability")
        ctx.write_csv("stability.csv", ["backend"] + [label for label, _ in sm.CATEGORIES],
                      [[b] + counts[b] for b in backends])
        folder = os.path.dirname(STABILITY_MATRIX)
        text = [
            f"Embedded from the committed matrix, not rerun by this suite (its {len(cells)} cells took "
            f"{stamp['seconds']:.0f} s): made by `{stamp['command']}` at commit {stamp['commit']} on "
            f"{stamp['date']} ({stamp['cores']} cores, {stamp['jobs']} cells at a time, one thread each). "
            "Each cell is one `shellnewton solve` on a coarse mesh of a bundled scene, with the end shell as "
            "given, half of it, or beyond it, and η from 1e-6 to 100; a cell counts as a minimum only when its "
            "report says the end point's inertia was checked (docs/stability.md). Distinct minima of a "
            "scene are told apart by their path energy: 'lowest' is the lowest any backend reached.",
            "",
            table(["backend"] + [label for label, _ in sm.CATEGORIES],
                  [[b] + counts[b] for b in backends]),
            "",
            f"![stability matrix, summary]({ctx.rel(png)})",
            "",
            "Per backend, every cell (text: which minimum, or the status, and the iterations): "
            + ", ".join(f"[{b}]({ctx.rel(os.path.join(folder, f'stability_matrix_{b}.png'))})" for b in backends)
            + f"; the full table: [stability_matrix.md]({ctx.rel(os.path.join(folder, 'stability_matrix.md'))}).",
        ]
        return [("Stability", "\n".join(text))]


# ---------------------------------------------------------------------------
# 6. The paper's criterion against a tight one: from the work-precision runs
# (the first iterate meeting ‖∇E‖² < 1e-8·K·n) and from Table 2.

class PaperCriterion(Benchmark):
    name = "paper_criterion"

    def plan(self, ctx):
        return []

    def collect(self, ctx):
        rows = []
        wp = ctx.collected.get("work_precision")
        for r in (wp or {}).get("runs", []):
            point = next((p for p in r["history"] if p["finest"] and p["gradient_norm"] < r["paper_gradient_tolerance"]),
                         None)
            if point is not None and "energy_error" in point:
                rows.append(["work_precision", r["scene_name"], r["vertices"], r["steps"], WorkPrecision.label(r),
                             point["iteration"], point["seconds"], point["energy_error"], point["vertex_error"]])
        table2 = ctx.collected.get("table2") or {"cases": []}
        for c in table2["cases"]:
            if "paper_criterion_solve" in c:
                rows.append(["table2", f"sphere {c['direction']} ({c['mesh']})", c["vertices"], c["steps"],
                             table2["settings"]["backend"], c["paper_criterion_solve"]["iterations"],
                             c["paper_criterion_solve"]["wall_seconds"], c["paper_criterion_vs_tight"],
                             c["paper_criterion_max_distance_aligned"]])
        ctx.write_csv("paper_criterion.csv", ["source", "scene", "vertices", "steps", "method", "iteration",
                                              "seconds", "energy_error", "vertex_error"], rows)
        return rows

    def sections(self, ctx, rows):
        if not rows:
            return [("The paper's criterion against a tight one",
                     "No run of this suite met the paper's criterion (or work_precision and table2 did not run).")]
        wp = [[r[1], r[2], r[3], r[4], r[5], fmt(r[6]), fmt(r[7]), fmt(r[8])] for r in rows if r[0] == "work_precision"]
        t2 = [[r[1], r[2], r[3], r[5], f"{r[7]:+.1e}", fmt(r[8])] for r in rows if r[0] == "table2"]
        text = [
            "The paper stops at ‖∇E‖² < 1e-8·K·n. How far that leaves E and the shells from the minimum: for every "
            "work-precision run that met it, at the first iterate that did (section 1's circles), the relative "
            "error of E and the largest vertex distance over the shell size against the scene's reference; "
            "for Table 2, a second solve from the linear interpolation stopped by the paper's criterion, against "
            "the tight solve (signed: E above the tight one is positive; distance after the best rigid motion, "
            "relative to the radius).",
            "",
        ]
        if wp:
            text += [table(["scene", "vertices", "K", "method", "iteration", "s", "E error", "vertex error"], wp), ""]
        if t2:
            text += [table(["Table 2 path", "vertices", "K", "iterations", "E − E tight (relative)",
                            "shell distance"], t2), ""]
        return [("The paper's criterion against a tight one", "\n".join(text))]


# ---------------------------------------------------------------------------
# 4. Scaling (bench_scale: icospheres r = 2 -> 1, newton-cg, the paper's criterion)

# The icosphere's linear interpolation already meets the paper's criterion
# (bench_scale at levels 3-5: 0 iterations), so the scaling runs to an
# absolute tolerance, as bench_scale's own runs (docs/scaling.md), and skip
# the end-point check, a factorisation of the whole path's Hessian (level 5:
# 116 s on the shared machine, more than the solve; level 6: past CHOLMOD's
# 32-bit limit).
SCALE_GTOL = 1e-9


class Scaling(Benchmark):
    name = "scaling"

    def design(self, ctx):
        """Per backend, the sweeps: icosphere levels at one K, K at one level; a cap in seconds per case."""
        if ctx.quick:
            return {"newton-cg": {"levels": [2, 3], "level_steps": 4, "steps": [2, 4, 8], "steps_level": 2,
                                  "caps": {}, "cap": 5}}
        return {
            # Levels 3..6: 642 to 40 962 vertices; K 2..32 at 2 562 vertices.
            "newton-cg": {"levels": [3, 4, 5, 6], "level_steps": 8, "steps": [2, 4, 8, 16, 32], "steps_level": 4,
                          "caps": {(5, 8): 40, (6, 8): 90, (4, 16): 30, (4, 32): 40, (4, 8): 20}, "cap": 15},
            # newton factorises the whole path's Hessian: 20 s at 2 562 vertices and K = 8 already, so its
            # sweeps stop there (docs/memory.md, docs/scaling.md).
            "newton": {"levels": [2, 3, 4], "level_steps": 8, "steps": [2, 4, 8], "steps_level": 3,
                       "caps": {(4, 8): 45}, "cap": 15},
        }

    def cases(self, ctx):
        """(backend, level, K, cap) in the order they run."""
        cases = []
        for backend, d in self.design(ctx).items():
            pairs = [(level, d["level_steps"]) for level in d["levels"]]
            pairs += [(d["steps_level"], k) for k in d["steps"] if (d["steps_level"], k) not in pairs]
            cases += [(backend, level, k, d["caps"].get((level, k), d["cap"])) for level, k in pairs]
        return cases

    def plan(self, ctx):
        exe = ctx.exe("bench_scale")
        return [Run(f"scale {backend} level {level} K {k}",
                    [exe, "--levels", str(level), "--steps", str(k), "--backends", backend,
                     "--gtol", repr(SCALE_GTOL), "--second-order-check", "0",
                     "--threads", str(ctx.threads), "--minutes", repr(cap / 60.0), "--out", ctx.runs_dir,
                     "--name", f"scale_{backend}_{level}_{k}"], cap, 8,
                    os.path.join(ctx.runs_dir, f"scale_{backend}_{level}_{k}.json"))
                for backend, level, k, cap in self.cases(ctx)]

    def collect(self, ctx):
        d = self.design(ctx)
        records = []
        for backend, level, k, cap in self.cases(ctx):
            where = f"bench_scale {backend} level {level} K {k}"
            try:
                loaded = ctx.load_run(f"scale_{backend}_{level}_{k}.json")
                if not isinstance(loaded, list) or len(loaded) != 1:
                    raise Malformed(f"{where}: not one case")
                r = loaded[0]
                if r.get("status") in ("crashed", "error", None):
                    raise Malformed(f"{where}: status {r.get('status')}: {r.get('message', '')}")
                require(r, {"status": str, "vertices": int, "steps": int, "unknowns": int, "iterations": int,
                            "wall_seconds": float, "cpu_seconds": float, "peak_rss_bytes": float, "timings": dict},
                        where)
            except Malformed as e:
                ctx.failures.append(f"scaling: {e}")
                continue
            r["backend"] = backend
            r["in_vertex_sweep"] = k == d[backend]["level_steps"]
            r["in_steps_sweep"] = level == d[backend]["steps_level"]
            r["cap_seconds"] = cap
            r["seconds_per_iteration"] = r["timings"]["total"] / max(r["iterations"], 1)
            records.append(r)
        ctx.write_json("scaling.json", {"cases": records})
        ctx.write_csv("scaling.csv", ["vertices", "steps", "unknowns", "status", "iterations", "wall_seconds",
                                      "seconds_per_iteration", "cpu_seconds", "peak_rss_bytes", "cap_seconds"],
                      [[r["vertices"], r["steps"], r["unknowns"], r["status"], r["iterations"], r["wall_seconds"],
                        r["seconds_per_iteration"], r["cpu_seconds"], r["peak_rss_bytes"], r["cap_seconds"]]
                       for r in records])
        return records

    @staticmethod
    def exponent(x, y):
        x, y = np.asarray(x, float), np.asarray(y, float)
        if len(x) < 2 or np.ptp(np.log(x)) == 0:
            return None
        slope, intercept = np.polyfit(np.log(x), np.log(y), 1)
        return float(slope), float(intercept)

    def sections(self, ctx, records):
        quantities = [("seconds_per_iteration", "time per iteration [s]", 1.0, False),
                      ("wall_seconds", "time to solution [s]", 1.0, True),
                      ("peak_rss_bytes", "peak resident memory [MB]", 1e-6, False)]
        backends = [b for b in self.design(ctx) if any(r["backend"] == b for r in records)]
        if not backends:
            return [("Scaling", "No case ran (see the failures above).")]
        sweeps = [("vertices", "in_vertex_sweep", "vertices per shell", "K"),
                  ("steps", "in_steps_sweep", "K (steps)", "vertices")]
        fig, axes = plt.subplots(2, 3, figsize=(15, 8.5), constrained_layout=True)
        fits = []
        for row, (xkey, sweep, xlabel, fixed) in enumerate(sweeps):
            for col, (key, label, scale, converged_only) in enumerate(quantities):
                ax = axes[row][col]
                every_x, every_y = [], []
                for backend in backends:
                    cases = sorted((r for r in records if r[sweep] and r["backend"] == backend),
                                   key=lambda r: r[xkey])
                    if not cases:
                        continue
                    colour = COLORS.get(backend, "k")
                    use = [r for r in cases if r["status"] in ("converged", "stationary") or not converged_only]
                    x = np.array([r[xkey] for r in use], float)
                    y = np.array([r[key] * scale for r in use], float)
                    every_x += [r[xkey] for r in cases]
                    fixed_value = cases[0]["steps" if fixed == "K" else "vertices"]
                    ax.loglog(x, y, "o", color=colour, label=f"{backend} ({fixed} = {fixed_value})")
                    others = [r for r in cases if r not in use]
                    if others:
                        ax.loglog([r[xkey] for r in others], [r[key] * scale for r in others], "x", color=colour,
                                  label=f"{backend}: not converged within its cap")
                    fit = self.exponent(x, y)
                    if fit is not None:
                        grid = np.geomspace(x.min(), x.max(), 20)
                        ax.loglog(grid, np.exp(fit[1]) * grid ** fit[0], "--", color=colour, linewidth=1,
                                  label=f"{backend} fit: exponent {fit[0]:.2f}")
                    fits.append([backend, xkey, label, None if fit is None else fit[0], len(x)])
                    every_y += list(y)
                for axis, values in ((ax.xaxis, np.array(every_x, float)), (ax.yaxis, np.array(every_y, float))):
                    axis.set_major_formatter(matplotlib.ticker.FormatStrFormatter("%g"))
                    # Minor ticks labelled only within a decade, where there are no major ones to read.
                    narrow = len(values) > 0 and values.max() < 10 * values.min()
                    axis.set_minor_formatter(matplotlib.ticker.FormatStrFormatter("%g") if narrow
                                             else matplotlib.ticker.NullFormatter())
                if xkey == "steps" and every_x:  # few K, each worth reading
                    ax.xaxis.set_major_locator(matplotlib.ticker.FixedLocator(sorted(set(every_x))))
                    ax.xaxis.set_minor_locator(matplotlib.ticker.NullLocator())
                ax.tick_params(which="minor", labelsize=7)
                ax.set_xlabel(xlabel)
                ax.set_ylabel(label)
                ax.grid(True, which="both", alpha=0.25)
                ax.legend(fontsize=7)
        fig.suptitle(f"Icosphere paths r = 2 → 1 (η = 1e-4, no fixed vertices) to ‖∇E‖ ≤ {SCALE_GTOL:g} "
                     f"({ctx.stamp['threads']} thread(s), load {ctx.stamp['load_average_start']} at start)",
                     fontsize=11)
        png, _ = ctx.save_figure(fig, "scaling")
        rows = [[r["backend"], r["vertices"], r["steps"], r["unknowns"], r["status"], r["iterations"],
                 fmt(r["seconds_per_iteration"]), fmt(r["wall_seconds"]), fmt(r["cpu_seconds"]),
                 fmt(r["peak_rss_bytes"] / 1e6), fmt(r["cap_seconds"])] for r in records]
        text = [
            "bench_scale, one process per case (peak memory from `wait4`), from the linear interpolation to "
            f"‖∇E‖ ≤ {SCALE_GTOL:g} (the linear interpolation of these spheres already meets the paper's "
            "criterion), without the end point's second-order check (status `stationary`), each case capped "
            "(then status `interrupted`). newton-cg, and newton on the smaller sizes: newton factorises the "
            "Hessian of the whole path (ipopt and kinsol too), whose fill grows faster than the unknowns; dfp "
            f"and lbfgs do not reach {SCALE_GTOL:g} within such caps. Exponents: least-squares slopes in log-log "
            "over the cases drawn (time to solution: cases that met the tolerance only).",
            "",
            table(["backend", "vertices", "K", "unknowns", "status", "iterations", "s/iteration", "wall s", "CPU s",
                   "peak MB", "cap s"], rows),
            "",
            table(["backend", "against", "quantity", "fitted exponent", "cases"],
                  [[b, s, q, "n/a" if p is None else f"{p:.2f}", n] for b, s, q, p, n in fits]),
            "",
            f"![scaling]({ctx.rel(png)})",
        ]
        return [("Scaling", "\n".join(text))]


# The suite: RESULTS.md holds these benchmarks' sections, in this order.
BENCHMARKS = [WorkPrecision(), Table2(), MeshIndependence(), Scaling(), Stability(), PaperCriterion()]


def execute(ctx, run, env):
    log_path = os.path.join(ctx.logs, run.name.replace(" ", "_").replace(",", "").replace("(", "").replace(")", "")
                            + ".log")
    # A run may overshoot its budget by its last iteration and its allowance; past twice that it is stuck.
    limit = 2 * run.planned + 60
    if os.path.exists(run.output):
        os.remove(run.output)
    start = time.monotonic()
    with open(log_path, "w") as log:
        log.write("$ " + " ".join(run.command) + "\n")
        log.flush()
        try:
            result = subprocess.run(run.command, cwd=REPO, stdout=log, stderr=subprocess.STDOUT, env=env,
                                    timeout=limit)
            if result.returncode != 0:
                run.error = f"exit status {result.returncode} (log: {log_path})"
            elif not os.path.exists(run.output):
                run.error = f"wrote no {run.output} (log: {log_path})"
        except subprocess.TimeoutExpired:
            run.error = f"still running after {limit:.0f} s, stopped (log: {log_path})"
        except OSError as e:
            run.error = str(e)
    run.seconds = time.monotonic() - start


def remove_stale(ctx, since):
    """After a whole suite: the per-run output and logs that this run did not write (benchmarks renamed or
    dropped since), so that the folder holds one run's results only."""
    for folder in (ctx.runs_dir, ctx.logs):
        for root, _, names in os.walk(folder):
            for name in names:
                path = os.path.join(root, name)
                if os.path.getmtime(path) < since:
                    os.remove(path)


def write_report(ctx, sections, runs, failures, total_seconds):
    planned = sum(r.planned for r in runs)
    lines = [
        "# Benchmark results",
        "",
        f"Made by `{ctx.command_line}` (bench/run_suite.py; do not edit by hand). "
        f"Stamp: {stamp_line(ctx.stamp)}; load average at the end {os.getloadavg()[0]:.2f}. "
        f"The suite took {total_seconds:.0f} s (planned at most {planned:.0f} s).",
        "",
    ]
    if ctx.shared_machine():
        lines += ["**The machine was shared during this run** (load average above): wall times are not reliable; "
                  "iteration and evaluation counts, energies and gradient norms are.", ""]
    if failures:
        lines += ["**Failures:**", ""] + [f"- {f}" for f in failures] + [""]
    for n, (title, body) in enumerate(sections, 1):
        lines += [f"## {n}. {title}", "", body, ""]
    lines += ["## Runs and their budgets", "",
              table(["run", "budget s", "allowance s", "took s", "outcome"],
                    [[r.name, fmt(r.budget), fmt(r.allowance), fmt(r.seconds), r.error or "ok"] for r in runs]),
              "",
              "Raw data (stamped like this file): " + ", ".join(
                  f"[{name}]({ctx.rel(os.path.join(ctx.out, name))})" for name in sorted(os.listdir(ctx.out))
                  if name.endswith((".json", ".csv"))) + f"; per-run output in [{ctx.rel(ctx.runs_dir)}/]"
              f"({ctx.rel(ctx.runs_dir)}/), logs in [{ctx.rel(ctx.logs)}/]({ctx.rel(ctx.logs)}/).", ""]
    with open(ctx.report, "w") as f:
        f.write("\n".join(lines))


class Parser(argparse.ArgumentParser):
    def error(self, message):  # bad input: one line, exit status 1
        print(f"run_suite.py: {message}", file=sys.stderr)
        sys.exit(1)


def main():
    parser = Parser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="small meshes, small K, two backends (CI)")
    parser.add_argument("--build-dir", default=os.path.join(REPO, "build"), help="the CMake build folder")
    parser.add_argument("--out", help="raw data and charts (default: bench/results/suite, quick: BUILD/suite-quick)")
    parser.add_argument("--report", help="the Markdown report (default: bench/RESULTS.md, quick: OUT/RESULTS.md)")
    parser.add_argument("--threads", type=int, default=int(os.environ.get("OMP_NUM_THREADS", os.cpu_count() or 1)),
                        help="threads per solve (default: $OMP_NUM_THREADS, else the cores)")
    parser.add_argument("--only", help="comma-separated benchmark names (" + ", ".join(b.name for b in BENCHMARKS)
                        + "); default: all")
    parser.add_argument("--scenes", help="work-precision scenes, comma-separated (" + ", ".join(SCENES)
                        + "); default: all (quick: " + ", ".join(QUICK_SCENES) + ")")
    parser.add_argument("--plan", action="store_true", help="print the budget plan and exit")
    args = parser.parse_args()
    if args.threads < 1:
        parser.error("--threads must be >= 1")
    if args.scenes:
        unknown = [n for n in args.scenes.split(",") if n not in (QUICK_SCENES if args.quick else SCENES)]
        if unknown:
            parser.error("unknown scene: " + ", ".join(unknown))
    chosen = BENCHMARKS
    if args.only:
        names = args.only.split(",")
        unknown = [n for n in names if n not in {b.name for b in BENCHMARKS}]
        if unknown:
            parser.error("unknown benchmark: " + ", ".join(unknown))
        chosen = [b for b in BENCHMARKS if b.name in names]

    try:
        ctx = Context(args)
        planned = [(b, b.plan(ctx)) for b in chosen]
    except (Malformed, OSError) as e:
        print(f"run_suite.py: {e}", file=sys.stderr)
        return 1
    runs = [r for _, rs in planned for r in rs]
    limit = PLANNED_QUICK_SECONDS if ctx.quick else PLANNED_FULL_SECONDS
    total = sum(r.planned for r in runs)
    print(f"Budget plan ({'quick' if ctx.quick else 'full'} mode, {ctx.threads} thread(s) per solve):")
    for r in runs:
        print(f"  {r.name:45s} budget {r.budget:6.0f} s + allowance {r.allowance:4.0f} s")
    print(f"  {'total':45s} {total:6.0f} s (limit {limit} s)")
    if total > limit:
        print(f"run_suite.py: the plan exceeds the limit of {limit} s", file=sys.stderr)
        return 1
    if args.plan:
        return 0
    try:
        ctx.make_folders()
    except OSError as e:
        print(f"run_suite.py: {e}", file=sys.stderr)
        return 1

    env = dict(os.environ, OMP_NUM_THREADS=str(ctx.threads), OPENBLAS_NUM_THREADS="1")
    started = time.monotonic()
    failures, sections = ctx.failures, []
    for benchmark, benchmark_runs in planned:
        for i, run in enumerate(benchmark_runs, 1):
            print(f"[{benchmark.name} {i}/{len(benchmark_runs)}] {run.name} (budget {run.budget:.0f} s) ...",
                  end=" ", flush=True)
            execute(ctx, run, env)
            print(f"{run.seconds:.1f} s" + (f": FAILED, {run.error}" if run.error else ""), flush=True)
            if run.error:
                failures.append(f"{run.name}: {run.error}")
        try:
            ctx.collected[benchmark.name] = benchmark.collect(ctx)
            sections += benchmark.sections(ctx, ctx.collected[benchmark.name])
        except Malformed as e:
            failures.append(f"{benchmark.name}: malformed output: {e}")
            print(f"run_suite.py: {benchmark.name}: malformed output: {e}", file=sys.stderr)
    elapsed = time.monotonic() - started
    if not args.only and not args.scenes:
        remove_stale(ctx, time.time() - elapsed)
    write_report(ctx, sections, runs, failures, elapsed)
    print(f"wrote {ctx.report} and {ctx.out}/ in {elapsed:.0f} s")
    if failures:
        print("run_suite.py: " + str(len(failures)) + " failure(s):\n  " + "\n  ".join(failures), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
