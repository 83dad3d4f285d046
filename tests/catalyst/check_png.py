#!/usr/bin/python3
r"""Checks that a pipeline's PNG has real content: not one colour, and the named colour maps present
over a real share of the picture (not only in the colour legend).

usage: check_png.py IMAGE.png --size W H --cmap NAME:MIN_FRACTION[:MIN_SPAN] [--cmap ...] [--crop F]
  NAME          a matplotlib colour map (ParaView's 'Cool to Warm' is matplotlib's 'coolwarm', the
                Viridis and Plasma presets are matplotlib's own)
  MIN_FRACTION  share of the analysed pixels whose colour lies within 12 (RGB units) of the map
  MIN_SPAN      share of the map those pixels cover (5th to 95th percentile of their position on it)
  --crop F      analyse the left F of the width only (the legend sits at the right); default 0.84
Exit 0 when every check holds, 1 (with the measured figures) otherwise.
"""
import argparse
import sys

import numpy as np
from PIL import Image
from matplotlib import colormaps

TOL = 12.0


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("image")
    ap.add_argument("--size", nargs=2, type=int, required=True)
    ap.add_argument("--cmap", action="append", default=[])
    ap.add_argument("--crop", type=float, default=0.84)
    a = ap.parse_args()

    img = np.asarray(Image.open(a.image).convert("RGB")).astype(np.float64)
    h, w, _ = img.shape
    failures = []
    if [w, h] != a.size:
        failures.append("size %dx%d, expected %dx%d" % (w, h, a.size[0], a.size[1]))
    region = img[:, : int(a.crop * w)].reshape(-1, 3)
    colours, counts = np.unique(region.astype(np.uint8), axis=0, return_counts=True)
    colours = colours.astype(np.float64)
    distinct = len(colours)
    spread = float(region.std(axis=0).max())
    report = ["%s: %dx%d, %d distinct colours, spread %.1f" % (a.image, w, h, distinct, spread)]
    if distinct < 100 or spread < 10:
        failures.append("nearly one colour (%d distinct colours, spread %.1f)" % (distinct, spread))

    for spec in a.cmap:
        parts = spec.split(":")
        name, min_frac = parts[0], float(parts[1])
        min_span = float(parts[2]) if len(parts) > 2 else 0.5
        lut = colormaps[name](np.linspace(0, 1, 256))[:, :3] * 255.0
        d = np.sqrt(((colours[:, None, :] - lut[None, :, :]) ** 2).sum(axis=2))  # distinct colours x 256
        nearest = d.argmin(axis=1)
        mapped = d[np.arange(len(colours)), nearest] < TOL
        frac = float(counts[mapped].sum()) / float(counts.sum())
        span = 0.0
        if mapped.any():  # 5th to 95th percentile of the mapped pixels' positions on the map
            pos, n = nearest[mapped], counts[mapped]
            order = np.argsort(pos)
            cum = np.cumsum(n[order]) / float(n.sum())
            lo, hi = pos[order][np.searchsorted(cum, 0.05)], pos[order][min(np.searchsorted(cum, 0.95), len(pos) - 1)]
            span = float(hi - lo) / 255.0
        report.append("  %s: %.1f%% of pixels on the map (need %.1f%%), span %.2f (need %.2f)" %
                      (name, 100 * frac, 100 * min_frac, span, min_span))
        if frac < min_frac or span < min_span:
            failures.append("colour map %s: %.2f%% of pixels, span %.2f" % (name, 100 * frac, span))
    print("\n".join(report))
    for f in failures:
        print("FAIL: " + f)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
