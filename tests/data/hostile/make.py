#!/usr/bin/env python3
"""Write the hostile GDSII corpus of issue 11 into this folder (plain Python, no packages).

Each file is a metasurface mask a careless or hostile user could hand to `metafab verify` or
`metafab backsim`; tests/hostile.rs runs both on every `*.gds` here (and on files derived from a
real layout by derive.py) and checks bounded time, memory and output size, and a one-line error
or a correct report. Database unit 1 nm, posts on layer 1/0 (the default PDK).

    python3 tests/data/hostile/make.py      # rewrites the committed files byte for byte
"""
import math
import os
import struct

HERE = os.path.dirname(os.path.abspath(__file__))


def real8(v):
    """GDSII 8-byte real (excess-64 base-16)."""
    if v == 0:
        return b"\0" * 8
    sign = 0x80 if v < 0 else 0
    v = abs(v)
    e = 0
    while v >= 1:
        v /= 16
        e += 1
    while v < 1 / 16:
        v *= 16
        e -= 1
    m = int(round(v * (1 << 56)))
    if m >= 1 << 56:
        m >>= 4
        e += 1
    return bytes([sign | (e + 64)]) + m.to_bytes(7, "big")


def rec(kind, dtype, data=b""):
    if len(data) % 2:
        data += b"\0"
    return struct.pack(">HBB", 4 + len(data), kind, dtype) + data


def i2(*v):
    return struct.pack(">%dh" % len(v), *v)


def i4(*v):
    return struct.pack(">%di" % len(v), *v)


def ascii(s):
    return s.encode()


class Lib:
    def __init__(self, name="hostile"):
        self.out = [
            rec(0x00, 2, i2(600)),
            rec(0x01, 2, i2(2026, 1, 1, 0, 0, 0) * 2),
            rec(0x02, 6, ascii(name)),
            rec(0x03, 5, real8(1e-3) + real8(1e-9)),
        ]

    def cell(self, name, elements):
        self.out.append(rec(0x05, 2, i2(2026, 1, 1, 0, 0, 0) * 2))
        self.out.append(rec(0x06, 6, ascii(name)))
        self.out.extend(elements)
        self.out.append(rec(0x07, 0))

    def bytes(self):
        return b"".join(self.out) + rec(0x04, 0)


def boundary(points, layer=1, datatype=0):
    pts = list(points) + [points[0]]
    xy = b"".join(i4(x, y) for x, y in pts)
    return (
        rec(0x08, 0)
        + rec(0x0D, 2, i2(layer))
        + rec(0x0E, 2, i2(datatype))
        + rec(0x10, 3, xy)
        + rec(0x11, 0)
    )


def ngon(n, r, cx=0, cy=0):
    return [
        (int(round(cx + r * math.cos(2 * math.pi * k / n))), int(round(cy + r * math.sin(2 * math.pi * k / n))))
        for k in range(n)
    ]


def post(d_nm=100.0, cx=0, cy=0):
    """A library post: a 32-gon of area-equivalent diameter d_nm."""
    n = 32
    r = d_nm / 2 * math.sqrt(2 * math.pi / (n * math.sin(2 * math.pi / n)))
    return boundary(ngon(n, r, cx, cy))


def sref(name, x=0, y=0):
    return rec(0x0A, 0) + rec(0x12, 6, ascii(name)) + rec(0x10, 3, i4(x, y)) + rec(0x11, 0)


def aref(name, cols, rows, dx, dy):
    xy = i4(0, 0, cols * dx, 0, 0, rows * dy)
    return rec(0x0B, 0) + rec(0x12, 6, ascii(name)) + rec(0x13, 2, i2(cols, rows)) + rec(0x10, 3, xy) + rec(0x11, 0)


def write(name, data):
    with open(os.path.join(HERE, name), "wb") as f:
        f.write(data)
    print(f"{name}: {len(data)} bytes")


def main():
    # 1e9 posts in 570 bytes: a 1000 x 1000 AREF of a post placed by a 1000 x 1 AREF.
    lib = Lib()
    lib.cell("P", [post()])
    lib.cell("A", [aref("P", 1000, 1000, 220, 220)])
    lib.cell("TOP", [aref("A", 1000, 1, 220_000, 0)])
    write("nested_aref_1e9_posts.gds", lib.bytes())

    # 2^31 posts: 31 levels of two stacked SREFs of the level below.
    lib = Lib()
    lib.cell("L0", [post()])
    for k in range(1, 32):
        lib.cell(f"L{k}", [sref(f"L{k-1}"), sref(f"L{k-1}", 220, 0)])
    write("doubling_sref_31_levels.gds", lib.bytes())

    # 2^31 polygons on a layer that is not posts.
    lib = Lib()
    lib.cell("L0", [boundary([(0, 0), (100, 0), (100, 100), (0, 100)], layer=100)])
    for k in range(1, 32):
        lib.cell(f"L{k}", [sref(f"L{k-1}"), sref(f"L{k-1}", 0, 220)])
    write("doubling_sref_31_levels_labels.gds", lib.bytes())

    # 1e9 instances of an empty cell, and one post: nothing to walk but the post.
    lib = Lib()
    lib.cell("E", [])
    lib.cell("A", [aref("E", 1000, 1000, 220, 220)])
    lib.cell("TOP", [aref("A", 1000, 1, 220_000, 0), post()])
    write("nested_aref_of_an_empty_cell.gds", lib.bytes())

    # One 64-gon of radius 100 um on the posts layer (650 bytes; once a 44 MB drc.json).
    lib = Lib()
    lib.cell("TOP", [boundary(ngon(64, 100_000))])
    write("one_64gon_radius_100um.gds", lib.bytes())

    # One 8190-gon of radius 1 mm (66 KB; once 6.6 GB, a 4.7 GB drc.json and a 1.8 GB verify.md).
    lib = Lib()
    lib.cell("TOP", [boundary(ngon(8190, 1_000_000))])
    write("one_8190gon_radius_1mm.gds", lib.bytes())

    # 200 posts stacked on one site, each its own BOUNDARY in the top cell (the duplicate path).
    lib = Lib()
    lib.cell("TOP", [post() for _ in range(200)])
    write("stacked_posts_200.gds", lib.bytes())

    # Posts at every 10 nm: a dense, off-lattice carpet in an AREF (40,000 irregular posts).
    lib = Lib()
    lib.cell("P", [post()])
    lib.cell("TOP", [aref("P", 200, 200, 10, 10)])
    write("off_lattice_carpet.gds", lib.bytes())

    # A reference cycle and a truncated file.
    lib = Lib()
    lib.cell("A", [sref("B"), post()])
    lib.cell("B", [sref("A")])
    lib.cell("TOP", [sref("A")])
    write("reference_cycle.gds", lib.bytes())
    lib = Lib()
    lib.cell("TOP", [post(), post(cx=220)])
    write("truncated.gds", lib.bytes()[:-37])


if __name__ == "__main__":
    main()
