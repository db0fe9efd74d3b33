#!/usr/bin/env python3
"""Benchmark: the back-simulation's cell model against point samples on the full reference lens,
in the same run, plus the ideal 7-level metasurface (`--ideal 7`). Prints efficiency against field
at the design wavelength, the worst MTF change and each run's wall time; writes
reports/bench/backsim_cell_model.json.

    cargo build --release && python3 examples/bench_cell_model.py [--bin target/release/metafab]

Needs `metafab run` outputs of the default recipe in --dir (default out/fisheye140).
"""
import argparse
import json
import os
import shutil
import subprocess
import tempfile
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", default=os.path.join(REPO, "target/release/metafab"))
    ap.add_argument("--dir", default=os.path.join(REPO, "out/fisheye140"))
    args = ap.parse_args()
    recipe = os.path.join(REPO, "layouts/fisheye140.toml")
    work = tempfile.mkdtemp(prefix="bench_cell_")
    runs = {}
    for name, extra, cli in [("point", 'cell_model = "point"\n', []), ("cell", "", []), ("ideal7 (cell)", "", ["--ideal", "7"])]:
        d = os.path.join(work, name.split()[0])
        os.makedirs(d)
        for f in ["design.json", "metasurface.gds", "aperture.gds"]:
            shutil.copy(os.path.join(args.dir, f), d)
        r = os.path.join(d, "r.toml")
        open(r, "w").write(open(recipe).read() + extra)
        t = time.perf_counter()
        p = subprocess.run([args.bin, "backsim", r, "--out", d, "--quiet"] + cli, capture_output=True, text=True)
        s = time.perf_counter() - t
        assert p.returncode == 0, p.stderr
        sub = "backsim_ideal7" if cli else "backsim"
        runs[name] = {"seconds": s, "report": json.load(open(os.path.join(d, sub, "mtf.json")))}
    rows = []
    pt, ce, idl = (runs[k]["report"]["fields"] for k in ["point", "cell", "ideal7 (cell)"])
    worst = {}
    for a, b in zip(pt, ce):
        d = max(max(abs(x[1] - y[1]) for x, y in zip(a[k], b[k])) for k in ["mtf_tangential", "mtf_sagittal"])
        w = a["wavelength_nm"]
        worst[w] = max(worst.get(w, 0.0), d)
    print(f"{'field':>6} {'point eff':>10} {'cell eff':>9} {'cell orders':>12} {'ideal7 eff':>11}")
    for a, b, c in zip(pt, ce, idl):
        if abs(a["wavelength_nm"] - 532) > 1:
            continue
        row = {"angle_deg": a["angle_deg"], "efficiency_point": a["efficiency"], "efficiency_cell": b["efficiency"],
               "cell_orders": b["power"]["cell_orders"], "efficiency_ideal7": c["efficiency"]}
        rows.append(row)
        print(f"{a['angle_deg']:6.0f} {a['efficiency']:10.4f} {b['efficiency']:9.4f} {b['power']['cell_orders']:12.4f} {c['efficiency']:11.4f}")
    times = {k: v["seconds"] for k, v in runs.items()}
    print("worst |dMTF| cell vs point by wavelength (nm):", {k: round(v, 4) for k, v in worst.items()})
    print("wall s:", {k: round(v, 1) for k, v in times.items()}, "cell/point", round(times["cell"] / times["point"], 3))
    os.makedirs(os.path.join(REPO, "reports/bench"), exist_ok=True)
    with open(os.path.join(REPO, "reports/bench/backsim_cell_model.json"), "w") as f:
        json.dump({"benchmark": "examples/bench_cell_model.py", "rows_532nm": rows, "worst_mtf_change_by_wavelength_nm": worst,
                   "seconds": times, "cell_over_point_time": times["cell"] / times["point"]}, f, indent=1)
        f.write("\n")
    shutil.rmtree(work)


if __name__ == "__main__":
    main()
