#!/usr/bin/env python3
"""Incidence weights for pdk/rules.toml [selection].

Usage:
  python3 examples/incidence_weights.py --per-field 70          # the PDK's default
  python3 examples/incidence_weights.py --area out/fisheye140/design.json

--per-field H: fields 0..H deg in 1 deg steps, equally weighted, each at its incidence in the
  substrate asin(sin(field) / 1.4607) (fused silica at 532 nm, Malitson 1965).
--area DESIGN: each radius bin of design.json's local_incidence.rows (those with rays) weighs
  its ring area 2 pi r dr; its mean local incidence (deg, substrate) is the angle.
Either way each angle's weight is split linearly between the neighbouring table angles
(0, 5, ..., 45 deg). Prints the `weight = [...]` line.
"""
import json
import math
import sys

ANGLES = [5.0 * i for i in range(10)]
N_SILICA_532 = 1.4607


def split(bins, a, w):
    i = min(int(a // 5), len(ANGLES) - 2)
    f = min(a / 5 - i, 1.0)
    bins[i] += w * (1 - f)
    bins[i + 1] += w * f


def main():
    bins = [0.0] * len(ANGLES)
    if sys.argv[1] == "--per-field":
        for f in range(0, int(sys.argv[2]) + 1):
            a = math.degrees(math.asin(math.sin(math.radians(f)) / N_SILICA_532))
            split(bins, a, 1.0)
    elif sys.argv[1] == "--area":
        li = json.load(open(sys.argv[2]))["local_incidence"]
        step = li["step_um"]
        for r in li["rows"]:
            if not r["rays"] or r["mean_deg"] is None:
                continue
            split(bins, r["mean_deg"], 2 * math.pi * max(r["radius_um"], step / 4) * step)
    else:
        sys.exit(__doc__)
    s = sum(bins)
    print("weight = [" + ", ".join("%.4f" % (b / s) for b in bins) + "]")


if __name__ == "__main__":
    main()
