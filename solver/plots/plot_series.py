#!/usr/bin/python3
"""Render the CSV series written by `caisson validate ... --plot FILE.png` into one PNG.

Each CSV starts with a comment line "# x label | y label | style" (style: line, points or loglog), then a header
row; the first column is x, the others are curves. Run with Debian's /usr/bin/python3 (matplotlib)."""
import argparse
import csv

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def read(path):
    with open(path) as f:
        meta = f.readline().lstrip("#").strip().split("|")
        rows = list(csv.reader(f))
    header, data = rows[0], [[float(v) for v in r] for r in rows[1:] if r]
    xl, yl, style = [m.strip() for m in (meta + ["", "", "line"])[:3]]
    return header, data, xl, yl, style


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--title", default="")
    ap.add_argument("--out", required=True)
    ap.add_argument("csv", nargs="+")
    a = ap.parse_args()
    fig, axes = plt.subplots(1, len(a.csv), figsize=(6 * len(a.csv), 4.5), squeeze=False)
    for ax, path in zip(axes[0], a.csv):
        header, data, xl, yl, style = read(path)
        xs = [r[0] for r in data]
        for c in range(1, len(header)):
            ys = [r[c] for r in data]
            kw = {"marker": "o", "linestyle": "none"} if (style == "points" and c == 1) else {}
            if style == "loglog":
                ax.loglog(xs, ys, marker="o", label=header[c])
                ref = [ys[0] * (xs[0] / x) ** 2 for x in xs]
                ax.loglog(xs, ref, "k--", label="second order")
            else:
                ax.plot(xs, ys, label=header[c], **kw)
        ax.set_xlabel(xl)
        ax.set_ylabel(yl)
        ax.grid(True, alpha=0.3)
        ax.legend()
    fig.suptitle(a.title, fontsize=9)
    fig.tight_layout()
    fig.savefig(a.out, dpi=110)


if __name__ == "__main__":
    main()
