#!/usr/bin/env python3
"""Benchmark: `metafab verify` on masks edited by hand in KLayout, against the clean masks and
against KLayout reading the same file (the peer), in the same run. Issue 11's "Must show":

  * the full reference lens re-saved by KLayout with a 300 nm square at x = 300 um and a
    32-gon pasted at (100.1, 100.1) um, on site (455, 455), in the top cell (both faults must be
    found at their places);
  * the full lens re-saved with one 300 nm square at x = 1, 10, 100, 1000 um (verify time
    against the stray polygon's distance, which must be flat);
  * a 220 um lens (785,349 posts) flattened by KLayout, every post a polygon in the top cell.

    cargo build --release
    python3 examples/bench_hostile.py [--bin target/release/metafab] [--python PY_WITH_KLAYOUT]

Needs a `metafab run` of the default recipe in out/fisheye140 (made if missing) and the
`klayout` Python package. Prints a table and writes reports/bench/verify_hostile.json. Times
are medians of --repeat runs; absolute times drift on shared machines, the ratios are the
result.
"""
import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def run(cmd, **kw):
    t = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True, **kw)
    return p, time.perf_counter() - t


KL_EDIT = r"""
import sys, math, time, klayout.db as db
src, dst, mode = sys.argv[1], sys.argv[2], sys.argv[3]
t = time.perf_counter()
ly = db.Layout(); ly.read(src)
read_s = time.perf_counter() - t
top = ly.top_cell(); li = ly.layer(1, 0)
if mode == "flatten":
    top.flatten(-1, True)
elif mode.startswith("square:"):
    x = int(round(float(mode[7:]) * 1000))
    top.shapes(li).insert(db.Box(x, 0, x + 300, 300))
elif mode == "two_faults":
    top.shapes(li).insert(db.Box(300000, 0, 300300, 300))
    c = 100100
    top.shapes(li).insert(db.Polygon([db.Point(round(c + 60 * math.cos(2 * math.pi * k / 32)), round(c + 60 * math.sin(2 * math.pi * k / 32))) for k in range(32)]))
if dst != "-":
    ly.write(dst)
print(read_s)
"""


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", default=os.path.join(REPO, "target/release/metafab"))
    ap.add_argument("--python", default=os.environ.get("METAFAB_PYTHON", sys.executable))
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--full", default=os.path.join(REPO, "out/fisheye140"))
    args = ap.parse_args()
    recipe = os.path.join(REPO, "layouts/fisheye140.toml")
    if not os.path.isfile(os.path.join(args.full, "metasurface.gds")):
        p, _ = run([args.bin, "run", recipe, "--out", args.full, "--quiet"])
        assert os.path.isfile(os.path.join(args.full, "metasurface.gds")), p.stderr
    work = tempfile.mkdtemp(prefix="bench_hostile_")
    rows = []

    def case(name, recipe, base, gds, expect):
        d = os.path.join(work, name)
        os.makedirs(d, exist_ok=True)
        for f in ["design.json", "aperture.gds"]:
            shutil.copy(os.path.join(base, f), d)
        if os.path.abspath(gds) != os.path.abspath(os.path.join(d, "metasurface.gds")):
            shutil.copy(gds, os.path.join(d, "metasurface.gds"))
        times, out = [], None
        for _ in range(args.repeat):
            p, s = run([args.bin, "verify", recipe, "--out", d, "--quiet", "--json"])
            assert p.returncode in (0, 3), f"{name}: {p.stderr}"
            times.append(s)
            out = json.loads(p.stdout)
        kl, _ = run([args.python, "-c", KL_EDIT, os.path.join(d, "metasurface.gds"), "-", "read"])
        kl_s = float(kl.stdout.strip())
        drc = json.load(open(os.path.join(d, "drc.json")))
        found = {}
        for v in drc["violations"]:
            for e in v["examples"]:
                found.setdefault(v["rule"], []).append(e["position_um"])
        ok = all(any(abs(p[0] - x) < 0.005 and abs(p[1] - y) < 0.005 for p in found.get(rule, [])) for rule, (x, y) in expect)
        row = {
            "case": name,
            "file_bytes": os.path.getsize(os.path.join(d, "metasurface.gds")),
            "verify_s": statistics.median(times),
            "klayout_read_s": kl_s,
            "ratio_to_klayout_read": statistics.median(times) / kl_s,
            "pass": drc["pass"],
            "failed_rules": {v["rule"]: v["count"] for v in drc["violations"] if v["count"] > 0},
            "planted_faults_found": ok,
        }
        rows.append(row)
        print(f"{name:32} {row['file_bytes']/1e6:9.1f} MB  verify {row['verify_s']:6.2f} s  "
              f"KLayout read {kl_s:6.2f} s  ratio {row['ratio_to_klayout_read']:5.2f}  "
              f"pass {str(drc['pass']):5}  faults found {ok}  {row['failed_rules']}", flush=True)
        return row

    full = args.full
    ms = os.path.join(full, "metasurface.gds")
    clean = case("full lens, clean", recipe, full, ms, [])
    edited = {}
    for mode, name in [("none", "full lens, KLayout re-save"), ("two_faults", "full lens, two planted faults")] + \
            [(f"square:{d}", f"full lens, square at {d:g} um") for d in (1.0, 10.0, 100.0, 1000.0)]:
        dst = os.path.join(work, mode.replace(":", "_") + ".gds")
        p, _ = run([args.python, "-c", KL_EDIT, ms, dst, mode])
        assert p.returncode == 0, p.stderr
        expect = []
        if mode == "two_faults":
            # (100.1, 100.1) um is site (455, 455): the pasted post is a second post there.
            expect = [("no_library_match", (300.15, 0.15)), ("no_library_match", (100.1, 100.1)),
                      ("extra_post", (100.1, 100.1))]
        elif mode.startswith("square:"):
            x = float(mode[7:])
            expect = [("no_library_match", (x + 0.15, 0.15))]
        edited[mode] = case(name, recipe, full, dst, expect)
        os.remove(dst)

    # The 220 um lens of tests/hostile.rs, flattened.
    small = os.path.join(work, "h220")
    os.makedirs(small, exist_ok=True)
    text = open(recipe).read()
    i = text.index("[backsim]")
    text = (text[:i] + '[backsim]\nfields_deg = [0.0]\nwavelengths_um = [0.532]\npolarisations = "te"\n')
    text = text.replace("half_fov_deg = 70.0", "half_fov_deg = 3.0").replace("diameter_um = 220.0", "diameter_um = 150.0", 1)
    text = text.replace("diameter_um = 1540.0", "diameter_um = 220.0").replace(
        "fields_deg = [0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 65.0, 70.0]\n\n[layout]", "fields_deg = [0.0, 1.5, 3.0]\n\n[layout]")
    sr = os.path.join(small, "h220.toml")
    open(sr, "w").write(text)
    for cmd in ["design", "layout"]:
        p, _ = run([args.bin, cmd, sr, "--out", os.path.join(small, "base"), "--quiet"])
        assert p.returncode == 0, p.stderr
    sb = os.path.join(small, "base")
    case("220 um lens, clean", sr, sb, os.path.join(sb, "metasurface.gds"), [])
    flat = os.path.join(small, "flattened.gds")
    p, _ = run([args.python, "-c", KL_EDIT, os.path.join(sb, "metasurface.gds"), flat, "flatten"])
    assert p.returncode == 0, p.stderr
    case("220 um lens, KLayout-flattened", sr, sb, flat, [])

    squares = [edited[f"square:{d}"]["verify_s"] for d in (1.0, 10.0, 100.0, 1000.0)]
    summary = {
        "two_faults_over_clean": edited["two_faults"]["verify_s"] / clean["verify_s"],
        "square_distance_um": [1, 10, 100, 1000],
        "square_verify_s": squares,
        "square_max_over_min": max(squares) / min(squares),
    }
    print(json.dumps(summary, indent=1))
    os.makedirs(os.path.join(REPO, "reports/bench"), exist_ok=True)
    with open(os.path.join(REPO, "reports/bench/verify_hostile.json"), "w") as f:
        json.dump({"benchmark": "examples/bench_hostile.py", "repeat": args.repeat, "rows": rows, "summary": summary}, f, indent=1)
        f.write("\n")
    shutil.rmtree(work)


if __name__ == "__main__":
    main()
