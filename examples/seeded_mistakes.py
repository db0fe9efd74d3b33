#!/usr/bin/env python3
"""The seven physics mistakes of issue 9, made again one at a time: each is applied to the
source, the whole suite runs (dev profile, --no-fail-fast), the source is restored, and the
failing tests are printed. Every mistake must fail at least one test.

Usage (from the repository root, KLayout's Python in METAFAB_PYTHON):
    python3 examples/seeded_mistakes.py [PREFIX ...]   # e.g. 3a 7
Restores each file even when interrupted between runs; do not run two at once.
"""
import os
import re
import subprocess
import sys

os.chdir(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
env = dict(os.environ)
M=[
 ("1 compare-mtf ignores sagittal","src/regress/mod.rs","let s = max_diff(&b.mtf_sagittal, &n.mtf_sagittal);","let s = 0.0;"),
 ("2 tangential DL cut-off halved","src/backsim/engine.rs","let vc_t = 2.0 * pupil.na_tangential / wl * 1e3;","let vc_t = pupil.na_tangential / wl * 1e3;"),
 ("3a band limit not applied (aliased kept)","src/backsim/propagate/asm.rs","Method::BandLimited(b) => (b, true),","Method::BandLimited(b) => (b, false),"),
 ("3b band limit test skipped","src/backsim/propagate/asm.rs","if !limit.admits(w) {","if false && !limit.admits(w) {"),
 ("4 normal-vector falls back to Laurent","src/rcwa/layer.rs","(Factorisation::NormalVector, Some(ie), Some(n)) =>","(Factorisation::Laurent, Some(ie), Some(n)) =>"),
 ("5a phase error: no global offset (c0 = 0)","src/verify/phase_error.rs","let c0 = z.z.1.atan2(z.z.0);","let c0 = 0.0 * z.z.1.atan2(z.z.0);"),
 ("5b phase error: offset not passed to the residual pass","src/verify/phase_error.rs","let acc = pass(c0, true);","let acc = pass(0.0, true);"),
 ("6 polarisation both = TE twice","src/backsim/engine.rs","Polarisations::Both => &[(Polarisation::Te, 0.5), (Polarisation::Tm, 0.5)],","Polarisations::Both => &[(Polarisation::Te, 0.5), (Polarisation::Te, 0.5)],"),
 ("7 pupil ring radius u R","src/design/pupil.rs","let rho = u.sqrt() * radius_um;","let rho = u * radius_um;"),
]
sel=sys.argv[1:] 
for name,f,old,new in M:
    if sel and not any(name.startswith(s) for s in sel): continue
    src=open(f).read()
    assert old in src,(name)
    open(f,'w').write(src.replace(old,new))
    try:
        out=subprocess.run(['cargo','test','--no-fail-fast','--','--skip','klayout_reads_full_lens'],capture_output=True,text=True,env=env).stdout
    finally:
        open(f,'w').write(src)
    fails=re.findall(r'^test (\S+) \.\.\. FAILED',out,re.M)
    print(f"{name}: {len(fails)} failing: {', '.join(fails) if fails else 'NONE (not caught)'}",flush=True)
