#!/usr/bin/env python3
"""Summarise a cargo-mutants run (mutants.out/outcomes.json) as the tables of reports/mutants.md.

Usage: python3 examples/mutants_report.py MUTANTS_OUT [NOTES.json [RERUN_OUT]] > table.md

NOTES.json maps a mutant's name to how it was resolved after the run ("caught by <test>" or
"equivalent: <why>"); mutants with a note are listed with it, the others as open. RERUN_OUT is
the output of the same command run again with --iterate after the new tests: a note that says
"caught" must then show the mutant caught there, else it is reported as open. Prints the
per-file counts and the list of missed and timed-out mutants. Standard library only.
"""

import json
import sys
from collections import defaultdict


def main():
    out = sys.argv[1]
    notes = json.load(open(sys.argv[2])) if len(sys.argv) > 2 else {}
    rerun = {}
    if len(sys.argv) > 3:
        for o in json.load(open(f"{sys.argv[3]}/outcomes.json"))["outcomes"]:
            sc = o["scenario"]
            if isinstance(sc, dict) and "Mutant" in sc:
                rerun[sc["Mutant"]["name"]] = o["summary"]
        for name, note in list(notes.items()):
            if note.startswith("caught"):
                got = rerun.get(name)
                if got in ("CaughtMutant", "Timeout"):
                    notes[name] = note + " (re-run: caught)"
                elif got is None:
                    notes[name] = note + " (not re-run)"
                else:
                    notes[name] = f"open: the note says caught, the re-run says {got}"
    d = json.load(open(f"{out}/outcomes.json"))
    per_file = defaultdict(lambda: defaultdict(int))
    missed, timeouts = [], []
    for o in d["outcomes"]:
        sc = o["scenario"]
        if not isinstance(sc, dict) or "Mutant" not in sc:
            continue
        m = sc["Mutant"]
        kind = o["summary"]
        per_file[m["file"]][kind] += 1
        if kind == "MissedMutant":
            missed.append(m["name"])
        elif kind == "Timeout":
            timeouts.append(m["name"])
    keys = ["CaughtMutant", "Timeout", "MissedMutant", "Unviable"]
    tot = defaultdict(int)
    print("| file | tried | caught | timeout | missed | unviable |")
    print("| --- | --- | --- | --- | --- | --- |")
    for f in sorted(per_file):
        c = per_file[f]
        n = sum(c[k] for k in keys)
        for k in keys:
            tot[k] += c[k]
        print(f"| `{f}` | {n} | {c['CaughtMutant']} | {c['Timeout']} | {c['MissedMutant']} | {c['Unviable']} |")
    n = sum(tot[k] for k in keys)
    print(f"| **all** | **{n}** | **{tot['CaughtMutant']}** | **{tot['Timeout']}** | **{tot['MissedMutant']}** | **{tot['Unviable']}** |")
    viable = n - tot["Unviable"]
    killed = tot["CaughtMutant"] + tot["Timeout"]
    print()
    print(f"Viable {viable}; caught or timed out {killed} ({100.0 * killed / max(viable, 1):.1f} %); missed {tot['MissedMutant']}.")
    resolved = sum(1 for m in missed if notes.get(m, "").startswith("caught"))
    confirmed = sum(1 for m in missed if notes.get(m, "").endswith("(re-run: caught)"))
    equivalent = sum(1 for m in missed if notes.get(m, "").startswith("equivalent"))
    if notes:
        if rerun:
            print(f"Re-run of the missed mutants with the new tests: {confirmed} of {resolved} confirmed caught, "
                  f"{resolved - confirmed} not re-run.")
        print(f"Of the missed: {resolved} now caught by a test added after the run, {equivalent} equivalent, "
              f"{len(missed) - resolved - equivalent} open. Caught counting those added tests: "
              f"{killed + resolved} of {viable} ({100.0 * (killed + resolved) / max(viable, 1):.1f} %); "
              f"of the non-equivalent viable mutants: {killed + resolved} of {viable - equivalent} "
              f"({100.0 * (killed + resolved) / max(viable - equivalent, 1):.1f} %).")
    print()
    print("| missed mutant | resolution |")
    print("| --- | --- |")
    for m in missed:
        print(f"| `{m}` | {notes.get(m, 'open')} |")
    if timeouts:
        print()
        print("Timed out (counted as caught: the mutant hangs or slows the suite past the limit):")
        print()
        for m in timeouts:
            print(f"- `{m}`")


if __name__ == "__main__":
    main()
