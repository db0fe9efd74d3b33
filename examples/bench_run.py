#!/usr/bin/env python3
"""`metafab run` on the default recipe: wall time of two binaries, interleaved, and whether
they write the same masks (peak RSS and per-stage seconds from run.json too). Used for redesigns
that must not change the output or slow the run; `--expect-change` for changes that are meant to
change the masks (then only the time and memory are compared).

    python3 examples/bench_run.py BEFORE_BIN BEFORE_CWD AFTER_BIN AFTER_CWD [--runs 3]

Each run is `BIN run layouts/fisheye140.toml --out DIR --quiet --force` from its CWD (a checkout
of that version, so each finds its own recipe and PDK). Prints a table and writes
reports/bench/run_before_after.json (relative to this script's repository)."""

import argparse, hashlib, json, os, shutil, statistics, subprocess, tempfile, time

ap = argparse.ArgumentParser()
ap.add_argument("before_bin"); ap.add_argument("before_cwd")
ap.add_argument("after_bin"); ap.add_argument("after_cwd")
ap.add_argument("--runs", type=int, default=3)
ap.add_argument("--expect-change", action="store_true")
ap.add_argument("--json", default="run_before_after.json", help="file name under reports/bench/")
a = ap.parse_args()

def sha(p):
    return hashlib.sha256(open(p, "rb").read()).hexdigest()

work = tempfile.mkdtemp(prefix="bench_run_")
times = {"before": [], "after": []}
rss = {"before": [], "after": []}
stages = {"before": [], "after": []}
masks = {}
for i in range(a.runs):
    for who, exe, cwd in [("before", a.before_bin, a.before_cwd), ("after", a.after_bin, a.after_cwd)]:
        out = os.path.join(work, who)
        shutil.rmtree(out, ignore_errors=True)
        t = time.perf_counter()
        pr = subprocess.Popen([exe, "run", "layouts/fisheye140.toml", "--out", out, "--quiet", "--force"],
                              cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        err = pr.stderr.read()
        _, status, ru = os.wait4(pr.pid, 0)
        dt = time.perf_counter() - t
        code = os.waitstatus_to_exitcode(status)
        # Exit 3 is compare-mtf reporting a regression (expected when the physics changes).
        if code not in (0, 3) or (code == 3 and not a.expect_change):
            raise SystemExit(f"{who} run {i}: exit {code}: {err.strip()}")
        times[who].append(dt)
        rss[who].append(ru.ru_maxrss / 1024.0)
        stages[who].append({s["stage"]: s.get("seconds") for s in json.load(open(os.path.join(out, "run.json")))["stages"]})
        masks[who] = {f: sha(os.path.join(out, f)) for f in ("metasurface.gds", "aperture.gds")}
shutil.rmtree(work, ignore_errors=True)

med = {k: statistics.median(v) for k, v in times.items()}
same = masks["before"] == masks["after"]
print(f"{'binary':<8} {'runs (s)':<28} {'median (s)':>10} {'peak RSS (MB)':>14}")
for k in ("before", "after"):
    print(f"{k:<8} {' '.join(f'{t:.1f}' for t in times[k]):<28} {med[k]:>10.1f} {max(rss[k]):>14.0f}")
    print(f"         stages (s): " + ", ".join(f"{n} {statistics.median([r[n] for r in stages[k]]):.1f}" for n in stages[k][0]))
print(f"ratio after/before (median): {med['after'] / med['before']:.3f}")
print(f"masks byte-identical: {same} (metasurface.gds {masks['after']['metasurface.gds'][:16]}..., aperture.gds {masks['after']['aperture.gds'][:16]}...)")
repo = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
os.makedirs(os.path.join(repo, "reports", "bench"), exist_ok=True)
with open(os.path.join(repo, "reports", "bench", a.json), "w") as f:
    json.dump({"command": "metafab run layouts/fisheye140.toml --out DIR --quiet --force",
               "nproc": os.cpu_count(), "seconds": times, "median_s": med,
               "ratio_after_over_before": med["after"] / med["before"],
               "peak_rss_mb": rss, "stage_seconds": stages,
               "masks_sha256": masks, "masks_identical": same}, f, indent=2)
    f.write("\n")
if not same and not a.expect_change:
    raise SystemExit(1)
