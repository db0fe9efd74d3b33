#!/usr/bin/env python3
"""Hostile masks derived from a real layout with KLayout (the edits a user makes by hand).

    python derive.py SRC.gds OUT_DIR [--distances 1,10,100,1000]

writes into OUT_DIR:
  flattened.gds          every post a polygon in the top cell (a flattening re-save)
  square_at_<d>um.gds    the mask re-saved with one 300 nm square in the top cell at x = d um
  two_faults.gds         re-saved with a 300 nm square at x = 100 um and a copy of a 32-gon post
                         pasted near (10.1, 10.1) um, i.e. between sites (the issue's two faults,
                         scaled to a small lens)
Needs the `klayout` Python package (tests/run.sh installs it).
"""
import math
import os
import sys

import klayout.db as db


def load(src):
    ly = db.Layout()
    ly.read(src)
    return ly, ly.top_cell(), ly.layer(1, 0)


def square_at(ly, top, li, x_um):
    x = int(round(x_um * 1000))
    top.shapes(li).insert(db.Box(x, 0, x + 300, 300))


def main():
    src, out = sys.argv[1], sys.argv[2]
    distances = [1.0, 10.0, 100.0, 1000.0]
    if "--distances" in sys.argv:
        distances = [float(d) for d in sys.argv[sys.argv.index("--distances") + 1].split(",")]
    os.makedirs(out, exist_ok=True)

    ly, top, li = load(src)
    top.flatten(-1, True)
    ly.write(os.path.join(out, "flattened.gds"))

    for d in distances:
        ly, top, li = load(src)
        square_at(ly, top, li, d)
        ly.write(os.path.join(out, f"square_at_{d:g}um.gds"))

    ly, top, li = load(src)
    square_at(ly, top, li, 100.0)
    c = 10_100
    pts = [
        db.Point(round(c + 60 * math.cos(2 * math.pi * k / 32)), round(c + 60 * math.sin(2 * math.pi * k / 32)))
        for k in range(32)
    ]
    top.shapes(li).insert(db.Polygon(pts))
    ly.write(os.path.join(out, "two_faults.gds"))


if __name__ == "__main__":
    main()
