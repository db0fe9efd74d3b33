"""KLayout read-back of the masks written by `metafab layout` (invoked by tests/layout.rs).

Usage: check_masks.py OUT_DIR X0 Y0 X1 Y1   (window in um)

Prints JSON: post counts (hierarchical total from instance multiplicities; KLayout's count of a
deep region built from the recursive shape iterator; the recursive shape iterator walked in
Python over the whole lens when it is small (the full lens takes 134 s that way), and per post
cell in a window), the aperture
film merged (polygons, holes, the bbox of the hole around the origin), the mark centres found on
both faces and the orientation flags. Never flattens the layout.
"""
import json
import sys
import time

import klayout.db as db


def main():
    out = sys.argv[1]
    w = [float(v) for v in sys.argv[2:6]]
    t0 = time.time()
    rep = json.load(open(out + "/layout.json"))
    layers = rep["layers"]

    def load(name):
        ly = db.Layout()
        ly.read(out + "/" + name)
        return ly

    res = {}
    ms = load("metasurface.gds")
    ap = load("aperture.gds")
    res["top_cells"] = {"metasurface": len(ms.top_cells()), "aperture": len(ap.top_cells())}
    top = ms.top_cell()
    lp = ms.find_layer(*layers["posts"])

    memo = {}

    def count(ci):
        if ci in memo:
            return memo[ci]
        c = ms.cell(ci)
        n = c.shapes(lp).size()
        for inst in c.each_inst():
            n += count(inst.cell_index) * inst.cell_inst.size()
        memo[ci] = n
        return n

    res["posts_total"] = count(top.cell_index())
    # KLayout's own count through the recursive shape iterator into a deep (hierarchical)
    # region: Region.count() is the flat number of shapes, without flattening the layout.
    dss = db.DeepShapeStore()  # must outlive the region
    deep = db.Region(top.begin_shapes_rec(lp), dss)
    res["posts_total_deep"] = deep.count()
    res["posts_hier_count_deep"] = deep.hier_count()
    if res["posts_total"] < 2_000_000:
        it = top.begin_shapes_rec(lp)
        n = 0
        while not it.at_end():
            n += 1
            it.next()
        res["posts_total_rec"] = n
    by_cell = {}
    placed = []
    it = top.begin_shapes_rec_overlapping(lp, db.DBox(w[0], w[1], w[2], w[3]))
    while not it.at_end():
        name = it.cell().name
        by_cell[name] = by_cell.get(name, 0) + 1
        c = (it.trans() * it.shape().bbox()).center()
        placed.append([c.x, c.y, int(name[1:])])
        it.next()
    res["window_by_cell"] = by_cell
    res["window_posts"] = sorted(placed)

    # Aperture film merged: the disc and the mark windows are holes.
    la = ap.find_layer(*layers["aperture"])
    reg = db.Region(ap.top_cell().begin_shapes_rec(la))
    reg.merge()
    polys = list(reg.each())
    res["aperture_polygons_merged"] = len(polys)
    holes = 0
    disc = None
    for p in polys:
        for h in range(p.holes()):
            holes += 1
            pts = list(p.each_point_hole(h))
            xs = [q.x for q in pts]
            ys = [q.y for q in pts]
            bb = [min(xs), min(ys), max(xs), max(ys)]
            if bb[0] < 0 < bb[2] and bb[1] < 0 < bb[3]:
                disc = bb
    res["aperture_holes"] = holes
    res["aperture_hole_bbox_dbu"] = disc

    def marks(ly, half, flag_key):
        lm = ly.find_layer(*layers["marks"])
        r = db.Region(ly.top_cell().begin_shapes_rec(lm))
        r.merge()
        centres = []
        flag = None
        for p in r.each():
            b = p.bbox()
            if b.width() == 2 * half and b.height() == 2 * half:
                centres.append([(b.left + b.right) // 2, (b.bottom + b.top) // 2])
            elif p.num_points() == 3:
                flag = [(b.left + b.right) // 2, (b.bottom + b.top) // 2]
        res[flag_key] = flag
        return centres

    def vernier_bars(ly):
        # Bars 2 um wide and 20 um (30 um for the centre bar) long, either way round.
        lm = ly.find_layer(*layers["marks"])
        r = db.Region(ly.top_cell().begin_shapes_rec(lm))
        r.merge()
        n = 0
        for p in r.each():
            b = p.bbox()
            dims = sorted([b.width(), b.height()])
            if p.num_points() == 4 and dims[0] == 2000 and dims[1] in (20000, 30000):
                n += 1
        return n

    m = rep["marks"]
    res["metasurface_marks_dbu"] = marks(ms, m["half_cross_dbu"], "metasurface_flag_centre_dbu")
    res["aperture_marks_dbu"] = marks(ap, m["half_frame_dbu"], "aperture_flag_centre_dbu")
    res["metasurface_vernier_bars"] = vernier_bars(ms)
    res["aperture_vernier_bars"] = vernier_bars(ap)
    res["seconds"] = time.time() - t0
    print(json.dumps(res))


main()
