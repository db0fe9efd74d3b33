#!/usr/bin/env python3
"""Area-weighted incidence weights for pdk/rules.toml [selection] from a design.json.

Usage: python3 examples/incidence_weights.py out/fisheye140/design.json

Each radius bin of local_incidence.rows (those with rays) weighs 2 pi r dr of metasurface
area; its mean local incidence (deg, substrate) is split linearly between the neighbouring
table angles (0, 5, ..., 45 deg). Prints the `weight = [...]` line.
"""
import json
import math
import sys

ANGLES = [5.0 * i for i in range(10)]


def main():
    d = json.load(open(sys.argv[1]))
    li = d["local_incidence"]
    step = li["step_um"]
    bins = [0.0] * len(ANGLES)
    for r in li["rows"]:
        if not r["rays"] or r["mean_deg"] is None:
            continue
        a, rad = r["mean_deg"], r["radius_um"]
        w = 2 * math.pi * max(rad, step / 4) * step
        i = min(int(a // 5), len(ANGLES) - 2)
        f = min(a / 5 - i, 1.0)
        bins[i] += w * (1 - f)
        bins[i + 1] += w * f
    s = sum(bins)
    print("weight = [" + ", ".join("%.4f" % (b / s) for b in bins) + "]")


if __name__ == "__main__":
    main()
