#!/usr/bin/env python3
"""KLayout's own width and space checks on a GDS (the peer of `metafab verify`'s min_width and
min_gap rules), tiled with KLayout's TilingProcessor over the whole top cell or a window.

Width: Region.width_check(min_feature, whole_edges=False, metric=Projection) (the Euclidean
default flags every small N-gon, BRIEF). Space: Region.space_check(min_gap) (Euclidean).
Violations are counted as KLayout's edge pairs and, to compare with metafab's per-post and
per-pair counts, as distinct posts (width) and distinct post pairs (space): each edge's midpoint
is mapped to its nearest lattice site (pitch --pitch-nm, lattice centred on the origin).

Usage: klayout_drc.py GDS [--layer 1/0] [--width-nm 60] [--space-nm 30] [--window x0,y0,x1,y1]
       [--tile-um 40] [--threads 2] [--pitch-nm 220] [--checks width,space]
Prints one JSON object on stdout.
"""
import argparse
import json
import time

import klayout.db as kdb


def site(x, y, pitch):
    return (round(x / pitch), round(y / pitch))


def run_check(layout, top, li, expr, frame, tile_dbu, border_dbu, threads):
    tp = kdb.TilingProcessor()
    tp.input("posts", layout, top.cell_index(), li)
    tp.dbu = layout.dbu
    if frame is not None:
        tp.frame = frame
    tp.tile_size(tile_dbu * layout.dbu, tile_dbu * layout.dbu)
    tp.tile_border(border_dbu * layout.dbu, border_dbu * layout.dbu)
    tp.threads = threads
    out = kdb.EdgePairs()
    tp.output("o", out)
    # Tiles overlap by the border: duplicates are removed by the caller (edge-pair sets).
    tp.queue("_output(o, %s)" % expr)
    t = time.perf_counter()
    tp.execute("check")
    return out, time.perf_counter() - t


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("gds")
    ap.add_argument("--layer", default="1/0")
    ap.add_argument("--width-nm", type=float, default=60.0)
    ap.add_argument("--space-nm", type=float, default=30.0)
    ap.add_argument("--window", default=None, help="x0,y0,x1,y1 in um")
    ap.add_argument("--tile-um", type=float, default=40.0)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--pitch-nm", type=float, default=220.0)
    ap.add_argument("--checks", default="width,space")
    a = ap.parse_args()
    t0 = time.perf_counter()
    layout = kdb.Layout()
    layout.read(a.gds)
    read_s = time.perf_counter() - t0
    top = layout.top_cell()
    l, d = (int(v) for v in a.layer.split("/"))
    li = layout.layer(l, d)
    dbu_nm = layout.dbu * 1000.0
    frame = None
    if a.window:
        x0, y0, x1, y1 = (float(v) for v in a.window.split(","))
        frame = kdb.DBox(x0, y0, x1, y1)
    pitch = a.pitch_nm / dbu_nm
    w = int(round(a.width_nm / dbu_nm))
    s = int(round(a.space_nm / dbu_nm))
    tile = int(round(a.tile_um * 1000.0 / dbu_nm))
    res = {"gds": a.gds, "read_s": read_s, "dbu_nm": dbu_nm, "window_um": a.window, "threads": a.threads, "tile_um": a.tile_um, "klayout": kdb.__version__ if hasattr(kdb, "__version__") else "?"}
    fx = None
    if frame is not None:
        fb = frame.to_itype(layout.dbu)
        fx = (fb.left, fb.bottom, fb.right, fb.top)

    def in_frame(p):
        return fx is None or (fx[0] <= p[0] <= fx[2] and fx[1] <= p[1] <= fx[3])

    checks = a.checks.split(",")
    if "width" in checks:
        ep, dt = run_check(layout, top, li, "posts.width_check(%d, false, Region.Projection)" % w, frame, tile, 2 * w + int(pitch), a.threads)
        posts = set()
        pairs = set()
        for e in ep.each():
            m1 = e.first.p1 + (e.first.p2 - e.first.p1) * 0.5
            m2 = e.second.p1 + (e.second.p2 - e.second.p1) * 0.5
            pairs.add(tuple(sorted([(e.first.p1.x, e.first.p1.y, e.first.p2.x, e.first.p2.y), (e.second.p1.x, e.second.p1.y, e.second.p2.x, e.second.p2.y)])))
            c = ((m1.x + m2.x) / 2.0, (m1.y + m2.y) / 2.0)
            if in_frame(c):
                posts.add(site(c[0], c[1], pitch))
        res["width_s"] = dt
        res["width_edge_pairs"] = len(pairs)
        res["width_posts"] = len(posts)
    if "space" in checks:
        ep, dt = run_check(layout, top, li, "posts.space_check(%d)" % s, frame, tile, 2 * s + int(pitch), a.threads)
        pp = set()
        pairs = set()
        for e in ep.each():
            m1 = e.first.p1 + (e.first.p2 - e.first.p1) * 0.5
            m2 = e.second.p1 + (e.second.p2 - e.second.p1) * 0.5
            pairs.add(tuple(sorted([(e.first.p1.x, e.first.p1.y, e.first.p2.x, e.first.p2.y), (e.second.p1.x, e.second.p1.y, e.second.p2.x, e.second.p2.y)])))
            c = ((m1.x + m2.x) / 2.0, (m1.y + m2.y) / 2.0)
            if in_frame(c):
                # Each edge lies on its post's boundary, within a post radius of its site.
                pp.add(tuple(sorted([site(m1.x, m1.y, pitch), site(m2.x, m2.y, pitch)])))
        res["space_s"] = dt
        res["space_edge_pairs"] = len(pairs)
        res["space_post_pairs"] = len(pp)
    res["total_s"] = time.perf_counter() - t0
    print(json.dumps(res))


if __name__ == "__main__":
    main()
