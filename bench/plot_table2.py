#!/usr/bin/python3
"""The paper's Table 2 against ours, from bench_table2's results (JSON): E_K
against K (the paper's values, our solve, our concentric optimum and
the K -> infinity extrapolation), the convergence |E_K - E_inf| in K on log
axes, and the gap between the solve and the concentric optimum.

    /usr/bin/python3 bench/plot_table2.py bench/results/table2.json [bench/results/sphere_symmetry.json] \
        -o bench/results/table2.png
"""
import argparse
import json

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt


def figure(runs):
    """The three panels from bench_table2's results: runs[0] the table, later ones add to the gap panel."""
    table = runs[0]
    solver = table["settings"].get("backend", "newton")
    fig, (energy, trend, gap) = plt.subplots(1, 3, figsize=(15, 4.4))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]

    def series(cases, mesh, direction):
        mine = sorted((c for c in cases if c["mesh"] == mesh and c["direction"] == direction), key=lambda c: c["steps"])
        return mine, [c["steps"] for c in mine]

    meshes = list(dict.fromkeys(c["mesh"] for c in table["cases"]))
    for direction, marker in (("2->1", "o"), ("1->2", "s")):
        first = table["cases"][0]["mesh"]
        mine, k = series(table["cases"], first, direction)
        energy.plot(k, [c["paper"] for c in mine], "kx", markersize=9, label=f"paper, r {direction}")
        for i, mesh in enumerate(meshes):
            mine, k = series(table["cases"], mesh, direction)
            n = mine[0]["vertices"]
            colour = colours[(2 * i + (direction == "1->2")) % len(colours)]
            label = f"{n} vertices, r {direction}"
            energy.plot(k, [c["solve"]["path_energy"] for c in mine], marker=marker, color=colour, linestyle="none",
                        label=label + ": " + solver)
            energy.plot(k, [c["concentric"]["path_energy"] for c in mine], color=colour, linestyle="--", linewidth=1,
                        label=label + ": concentric")
            fit = next((f for f in table["extrapolation"] if f["mesh"] == mesh and f["direction"] == direction), None)
            if fit and fit["solved"]["valid"]:
                e_inf = fit["solved"]["path_energy"]
                energy.axhline(e_inf, color=colour, linestyle=":", linewidth=1)
                trend.loglog(k, [c["solve"]["path_energy"] - e_inf for c in mine], marker=marker, color=colour,
                             label=f"{label}: p = {fit['solved']['order']:.2f}")
    energy.set_xscale("log", base=2)
    energy.set_xlabel("K (steps)")
    energy.set_ylabel("path energy E_K")
    energy.set_title("Table 2: spheres r = 2 <-> 1, eta = 1e-4 (dotted: E_inf)")
    trend.set_xlabel("K (steps)")
    trend.set_ylabel("E_K - E_inf (fit through K = 2, 4, 8)")
    trend.set_title("convergence in K")

    # Every mesh of every file: the solve's E below the concentric optimum.
    i = 0
    for run in runs:
        for mesh in dict.fromkeys(c["mesh"] for c in run["cases"]):
            for direction, marker in (("2->1", "o"), ("1->2", "s")):
                mine = [c for c in series(run["cases"], mesh, direction)[0] if c["steps"] > 1]
                if not mine:
                    continue
                values = [max(-c["quadratic_gap"], 1e-17) for c in mine]
                gap.semilogy([c["steps"] for c in mine], values, marker=marker, color=colours[i % len(colours)],
                             label=f"{mine[0]['vertices']} v ({mesh}), r {direction}")
            i += 1
    gap.text(0.02, 0.04, "at 1e-17: at round-off (the icosahedron)", transform=gap.transAxes, fontsize=7)
    gap.set_xscale("log", base=2)
    gap.set_xlabel("K (steps)")
    gap.set_ylabel("(E_concentric - E_solved) / E (quadratic estimate)")
    gap.set_title("how far the optimum is from concentric")
    for axis in (energy, trend, gap):
        axis.grid(True, which="both", alpha=0.3)
        if axis.get_legend_handles_labels()[0]:
            axis.legend(fontsize=6)
    fig.tight_layout()
    return fig


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("results", nargs="+", help="table2.json first; more files add to the gap panel only")
    parser.add_argument("-o", "--output", default="bench/results/table2.png")
    args = parser.parse_args()
    figure([json.load(open(path)) for path in args.results]).savefig(args.output, dpi=130)
    print(args.output)


if __name__ == "__main__":
    main()
