#!/usr/bin/env python3
"""Re-run chosen missed mutants of a cargo-mutants output with the current tests: apply each
mutant's diff, run the suite, record caught/missed, restore. Writes outcomes.json in the same
shape as cargo-mutants (summary per mutant) for examples/mutants_report.py."""
import json, os, subprocess, sys, time
first, workdir, notes_path, out = sys.argv[1:5]
notes = json.load(open(notes_path))
d = json.load(open(f"{first}/outcomes.json"))
env = dict(os.environ)
res = []
for o in d["outcomes"]:
    sc = o["scenario"]
    if not (isinstance(sc, dict) and o["summary"] == "MissedMutant"):
        continue
    m = sc["Mutant"]
    if not notes.get(m["name"], "").startswith("caught"):
        continue
    f = os.path.join(workdir, m["file"])
    orig = open(f).read()
    diff = f"{first}/{o['diff_path']}"
    r = subprocess.run(["patch", "-s", f, diff], capture_output=True, text=True)
    if r.returncode != 0:
        open(f, "w").write(orig)
        print("PATCH FAILED", m["name"], r.stdout, r.stderr, flush=True)
        continue
    t = time.time()
    try:
        b = subprocess.run(["cargo", "test", "--lib", "--test", "tests", "--no-run"], cwd=workdir, capture_output=True, text=True, env=env)
        if b.returncode != 0:
            summary = "Unviable"
        else:
            try:
                tr = subprocess.run(["cargo", "test", "--lib", "--test", "tests", "--", "--skip", "klayout_reads_full_lens"], cwd=workdir, capture_output=True, text=True, env=env, timeout=120)
                summary = "MissedMutant" if tr.returncode == 0 else "CaughtMutant"
            except subprocess.TimeoutExpired:
                summary = "Timeout"
    finally:
        open(f, "w").write(orig)
    print(f"{summary:13s} {m['name']} ({time.time() - t:.0f} s)", flush=True)
    res.append({"scenario": {"Mutant": m}, "summary": summary})
json.dump({"outcomes": res}, open(out, "w"), indent=1)
