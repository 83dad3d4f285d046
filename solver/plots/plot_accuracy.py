#!/usr/bin/python3
"""Draw `caisson bench accuracy --csv FILE`: one panel per case, relative error against wall time (log-log), one
marker per precision / lattice / collision, labelled with the particle diameter in cells; the Pareto front (no
other run is both faster and more accurate) joined by a line. Run with Debian's /usr/bin/python3 (matplotlib)."""
import argparse
import csv

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def pareto(points):
    """The runs no other run beats in both wall time and error, by increasing wall time."""
    front, best = [], float("inf")
    for p in sorted(points, key=lambda r: (r["wall"], r["err"])):
        if p["err"] < best:
            front.append(p)
            best = p["err"]
    return front


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("csv")
    ap.add_argument("--out", required=True)
    ap.add_argument("--title", default="")
    a = ap.parse_args()
    with open(a.csv) as f:
        rows = [dict(r, wall=float(r["wall_seconds"]), err=max(float(r["rel_error"]), 1e-6)) for r in csv.DictReader(f)]
    if not rows:
        raise SystemExit(f"{a.csv}: no runs")
    cases = sorted({r["case"] for r in rows})
    fig, axes = plt.subplots(1, len(cases), figsize=(6.5 * len(cases), 5), squeeze=False)
    markers = "osD^v<>p"
    for ax, case in zip(axes[0], cases):
        sel = [r for r in rows if r["case"] == case]
        kinds = sorted({(r["precision"], r["lattice"], r["collision"]) for r in sel})
        for i, kind in enumerate(kinds):
            pts = [r for r in sel if (r["precision"], r["lattice"], r["collision"]) == kind]
            ax.scatter([r["wall"] for r in pts], [r["err"] for r in pts], marker=markers[i % len(markers)], s=45,
                       label=" ".join(kind))
            for r in pts:
                ax.annotate(r["diameter_cells"], (r["wall"], r["err"]), fontsize=7, xytext=(3, 3),
                            textcoords="offset points")
        front = pareto(sel)
        ax.plot([r["wall"] for r in front], [r["err"] for r in front], "k-", lw=1, alpha=0.6, label="Pareto front")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("wall time (s)")
        ax.set_ylabel("relative error")
        ax.set_title(case + " (labels: diameter in cells)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(a.title)
    fig.tight_layout()
    fig.savefig(a.out, dpi=110)


if __name__ == "__main__":
    main()
