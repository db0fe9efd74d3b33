"""Peer for examples/bench_layout.rs: the same metasurface with gdstk's best hierarchy.

Usage: gdstk_layout.py SITES_JSON OUT_GDS

SITES_JSON (written by the benchmark from metafab's own lookup) gives the pitch, the post
polygons (integer nm), the octant column ends and a binary file of post indices: the open
octant column by column (i = 2.., j = 1..jend(i)), then the axis (i = 1..imax), the diagonal
(i = 1..diag_max) and the centre. This script builds what a careful gdstk user would: seven post
cells, an octant cell with arrays (columns=1, rows=n) for runs of identical posts along each
column, axis and diagonal cells, and a top cell placing the octant 8 times, the axis and
diagonal 4 times and the centre post once. Coordinates are integer nm with unit = precision =
1e-9, which sidesteps gdstk's 1e-6/1e-9 scaling bug (BRIEF). Prints a JSON summary on stdout.
"""
import json
import math
import sys
import time

import gdstk
import numpy as np


def main():
    t0 = time.time()
    meta = json.load(open(sys.argv[1]))
    data = np.fromfile(meta["bin"], dtype=np.uint8)
    p = meta["pitch_dbu"]
    lib = gdstk.Library(name=meta["lib_name"], unit=1e-9, precision=1e-9)
    posts = []
    for k, verts in enumerate(meta["post_vertices_dbu"]):
        c = gdstk.Cell(f"P{k}")
        c.add(gdstk.Polygon(verts, layer=meta["layer"][0], datatype=meta["layer"][1]))
        posts.append(c)
    counts = [0] * len(posts)
    oct_cell = gdstk.Cell("OCTANT")
    pos = 0
    refs = arefs = 0
    for i, jend in zip(meta["octant_columns"], meta["octant_jend"]):
        row = data[pos:pos + jend]
        pos += jend
        x = i * p
        # Runs of equal posts along the column.
        change = np.flatnonzero(np.diff(row)) + 1
        starts = np.concatenate(([0], change))
        ends = np.concatenate((change, [jend]))
        for s, e in zip(starts.tolist(), ends.tolist()):
            k = int(row[s])
            n = e - s
            counts[k] += 8 * n
            if n >= 2:
                oct_cell.add(gdstk.Reference(posts[k], (x, (s + 1) * p), columns=1, rows=n, spacing=(p, p)))
                arefs += 1
            else:
                oct_cell.add(gdstk.Reference(posts[k], (x, (s + 1) * p)))
                refs += 1
    axis = gdstk.Cell("AXIS")
    for i in range(1, meta["imax"] + 1):
        k = int(data[pos]); pos += 1
        counts[k] += 4
        axis.add(gdstk.Reference(posts[k], (i * p, 0)))
    diag = gdstk.Cell("DIAGONAL")
    for i in range(1, meta["diag_max"] + 1):
        k = int(data[pos]); pos += 1
        counts[k] += 4
        diag.add(gdstk.Reference(posts[k], (i * p, i * p)))
    k0 = int(data[pos]); pos += 1
    counts[k0] += 1
    assert pos == len(data), (pos, len(data))
    top = gdstk.Cell(meta["top_name"])
    for refl in (False, True):
        for q in range(4):
            top.add(gdstk.Reference(oct_cell, (0, 0), rotation=q * math.pi / 2, x_reflection=refl))
    for q in range(4):
        top.add(gdstk.Reference(axis, (0, 0), rotation=q * math.pi / 2))
        top.add(gdstk.Reference(diag, (0, 0), rotation=q * math.pi / 2))
    top.add(gdstk.Reference(posts[k0], (0, 0)))
    lib.add(top, oct_cell, axis, diag, *[c for c, n in zip(posts, counts) if n > 0])
    t1 = time.time()
    lib.write_gds(sys.argv[2])
    t2 = time.time()
    print(json.dumps({
        "posts": sum(counts),
        "posts_by_cell": counts,
        "srefs": refs,
        "arefs": arefs,
        "seconds_build": t1 - t0,
        "seconds_write": t2 - t1,
        "gdstk_version": gdstk.__version__,
    }))


main()
