#!/usr/bin/python3
"""Pictures of a suction-bucket run directory written by `caisson run`:
  RUN/images/dP_embedment.png  dP and the wall embedment against time (piping onset marked when detected)
  RUN/images/bed.png           the bed at the end: spheres seen along y (depth), coloured by accumulated
                               displacement, with the wall
Reads RUN/monitors.csv, RUN/particles.csv, RUN/scene.toml and RUN/summary.toml (when present).
Run with Debian's /usr/bin/python3 (matplotlib)."""
import argparse
import csv
import math
import os
import tomllib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.collections import PatchCollection  # noqa: E402
from matplotlib.patches import Circle, Rectangle  # noqa: E402


def num(v):
    return float(v) if v not in ("", "nan") else math.nan


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("run_dir")
    a = ap.parse_args()
    run = a.run_dir
    os.makedirs(os.path.join(run, "images"), exist_ok=True)
    with open(os.path.join(run, "scene.toml"), "rb") as f:
        scene = tomllib.load(f)
    rows = list(csv.DictReader(open(os.path.join(run, "monitors.csv"))))
    t = [num(r["time_s"]) for r in rows]
    summary = {}
    spath = os.path.join(run, "summary.toml")
    if os.path.exists(spath):
        with open(spath, "rb") as f:
            summary = tomllib.load(f)
    piping = summary.get("piping", {})

    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    ax1.plot(t, [num(r["dP_Pa"]) for r in rows], color="tab:blue")
    ax1.set_ylabel("dP (Pa)")
    ax2.plot(t, [1e3 * num(r["embedment_m"]) for r in rows], color="tab:green")
    ax2.set_ylabel("embedment (mm)")
    ax2.set_xlabel("time (s)")
    if piping.get("detected"):
        for ax in (ax1, ax2):
            ax.axvline(piping["onset_time_s"], color="tab:red", ls="--", label="piping onset")
        ax1.legend()
    ax1.set_title("{}: dP at 95% height across the wall, and embedment".format(scene["scene"]["name"]))
    fig.tight_layout()
    fig.savefig(os.path.join(run, "images", "dP_embedment.png"), dpi=110)
    plt.close(fig)

    ppath = os.path.join(run, "particles.csv")
    if not os.path.exists(ppath):
        return
    P = list(csv.DictReader(open(ppath)))
    W, _, H = scene["domain"]["size_m"]
    fig, ax = plt.subplots(figsize=(7, 7 * H / W))
    # far spheres first, so the nearest (smallest y) are drawn on top
    P.sort(key=lambda r: -num(r["y_m"]))
    circles = [Circle((1e3 * num(r["x_m"]), 1e3 * num(r["z_m"])), 1e3 * num(r["radius_m"])) for r in P]
    disp = [1e3 * num(r["displacement_m"]) for r in P]
    pc = PatchCollection(circles, cmap="viridis", edgecolor="k", linewidth=0.2)
    pc.set_array(disp)
    pc.set_clim(0, max(3.0, max(disp) if disp else 1))
    ax.add_collection(pc)
    fig.colorbar(pc, ax=ax, label="accumulated displacement (mm)")
    w = scene.get("wall")
    if w:
        lo, hi = w["min_m"], w["max_m"]
        tip = summary.get("wall", {}).get("tip_m", lo[2])  # where a free wall is at the end
        ax.add_patch(Rectangle((1e3 * lo[0], 1e3 * tip), 1e3 * (hi[0] - lo[0]), 1e3 * (H - tip), color="0.4",
                               alpha=0.85))
    ax.set_xlim(0, 1e3 * W)
    ax.set_ylim(0, 1e3 * H)
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("z (mm)")
    title = "bed at t = {:.3g} s".format(t[-1])
    if piping.get("detected"):
        title += ", piping from t = {:.3g} s".format(piping["onset_time_s"])
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(os.path.join(run, "images", "bed.png"), dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
