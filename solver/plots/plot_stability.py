#!/usr/bin/python3
"""Draw the stability map written by `caisson bench stability --csv FILE`: one panel per LES setting, tau - 1/2
(log) against the lid's Mach number; stable runs as filled circles, failed ones as crosses labelled with the step
at which they failed. Run with Debian's /usr/bin/python3 (matplotlib)."""
import argparse
import csv

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("csv")
    ap.add_argument("--out", required=True)
    ap.add_argument("--title", default="")
    a = ap.parse_args()
    with open(a.csv) as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise SystemExit(f"{a.csv}: no runs")
    les_values = sorted({r["les"] for r in rows})
    fig, axes = plt.subplots(1, len(les_values), figsize=(6 * len(les_values), 4.8), squeeze=False, sharey=True)
    for ax, les in zip(axes[0], les_values):
        sel = [r for r in rows if r["les"] == les]
        for stable, marker, colour, label in ((1, "o", "tab:green", "stable"), (0, "x", "tab:red", "failed")):
            pts = [r for r in sel if int(r["stable"]) == stable]
            if not pts:
                continue
            ax.scatter([float(r["mach"]) for r in pts], [float(r["tau"]) - 0.5 for r in pts], marker=marker,
                       color=colour, s=60, label=label)
            if not stable:
                for r in pts:
                    ax.annotate(r["failed_step"], (float(r["mach"]), float(r["tau"]) - 0.5), fontsize=7,
                                xytext=(4, 3), textcoords="offset points")
        ax.set_yscale("log")
        ax.set_xlabel("lid Mach number u sqrt(3)")
        ax.set_title(f"LES {'on' if les == '1' else 'off'}")
        ax.grid(True, which="both", alpha=0.3)
    axes[0][0].set_ylabel("tau - 1/2")
    handles, labels = {}, {}
    for ax in axes[0]:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(lab, h)
    fig.suptitle(a.title)
    fig.tight_layout(rect=(0, 0, 1, 0.93))
    fig.legend(list(handles.values()), list(handles.keys()), loc="upper right", ncol=2)
    fig.savefig(a.out, dpi=110)


if __name__ == "__main__":
    main()
