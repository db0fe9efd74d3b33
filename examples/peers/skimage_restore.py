"""scikit-image peer of metafab's shift-invariant restorers (src/restore/wiener.rs, rl.rs), run
by examples/bench_restore.rs on the captures it makes.

Usage: python skimage_restore.py PARAMS.json  (or the JSON itself as the one argument). PARAMS:
{"repeats": R, "cases": [{"size": S, "capture": npy, "kernel": npy, "truth": npy,
"out_dir": dir, "balance_matched": b, "balance_sweep": [b1, ...], "rl_iterations": [n1, ...],
"repeats": R (optional, per case), and optionally "rng_seed": seed, "repeats_slow": R2,
"rl_target_psnr_interior": dB, "border": px, "rl_sweep": [n1, ...]}]}.

Per case it runs, each timed over R repeats (median reported; wall time by
time.perf_counter, and process CPU time by time.process_time):
  wiener(image, psf, balance, clip=False) at balance_matched (set by the caller from metafab's
  regularisation) and at the "oracle balance": the balance of balance_sweep whose result has
  the least squared error against the truth (the sweep itself is not timed);
  richardson_lucy(image, psf, num_iter=n, clip=False) for each n of rl_iterations;
  with rng_seed, unsupervised_wiener(image, psf, clip=False, rng=seed) (R2 repeats);
  with rl_target_psnr_interior, richardson_lucy at the first count of rl_sweep whose PSNR
  (peak 1, a border of `border` px left out) reaches the target (R2 repeats).
Restored images go to out_dir as .npy (float64); the JSON of timings goes to stdout. The truth
is read only to pick the oracle balance and the iteration count that reaches the target. Venv outside the repository:
python3 -m venv /tmp/skv && /tmp/skv/bin/pip install scikit-image numpy.
"""
import json
import os
import statistics
import sys
import time

import numpy as np
import scipy
import skimage
from skimage.restoration import richardson_lucy, unsupervised_wiener, wiener


def timed(f, repeats):
    """(result of the last call, median wall seconds, all wall seconds, median process CPU
    seconds) of `repeats` calls of f(): wall by time.perf_counter, CPU by time.process_time
    (the machine is shared, so CPU time is the steadier of the two)."""
    times = []
    cpu = []
    out = None
    for _ in range(repeats):
        c = time.process_time()
        t = time.perf_counter()
        out = f()
        times.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    return out, statistics.median(times), times, statistics.median(cpu)


def run_case(c, repeats):
    y = np.load(c["capture"])
    psf = np.load(c["kernel"])
    truth = np.load(c["truth"])
    out_dir = c["out_dir"]
    r = c.get("repeats", repeats)
    res = {"size": c["size"], "repeats": r}

    b = c["balance_matched"]
    x, med, all_t, cpu = timed(lambda: wiener(y, psf, b, clip=False), r)
    path = os.path.join(out_dir, "sk_wiener_matched.npy")
    np.save(path, x)
    res["wiener_matched"] = {"balance": b, "median_s": med, "times_s": all_t,
                             "cpu_median_s": cpu, "output": path}

    sweep = []
    for bal in c["balance_sweep"]:
        e = float(np.mean((wiener(y, psf, bal, clip=False) - truth) ** 2))
        sweep.append([bal, e])
    best = min(sweep, key=lambda p: p[1])[0]
    x, med, all_t, cpu = timed(lambda: wiener(y, psf, best, clip=False), r)
    path = os.path.join(out_dir, "sk_wiener_oracle.npy")
    np.save(path, x)
    res["wiener_oracle"] = {"balance": best, "median_s": med, "times_s": all_t,
                            "cpu_median_s": cpu, "output": path,
                            "sweep_balance_mse": sweep}

    # skimage's self-tuned Wiener (a Gibbs sampler over the noise and prior precisions, its
    # Laplacian prior): the peer of ours with the noise model and the fitted spectrum.
    if "rng_seed" in c:
        seed = c["rng_seed"]
        x, med, all_t, cpu = timed(
            lambda: unsupervised_wiener(y, psf, clip=False, rng=seed)[0],
            c.get("repeats_slow", r))
        path = os.path.join(out_dir, "sk_unsupervised_wiener.npy")
        np.save(path, x)
        res["unsupervised_wiener"] = {"call": f"unsupervised_wiener(image, psf, clip=False, rng={seed})",
                                      "median_s": med, "times_s": all_t,
                                      "cpu_median_s": cpu, "output": path}

    # Richardson-Lucy run to the caller's interior PSNR: the first count of rl_sweep that
    # reaches it (the sweep stops there, or once the PSNR falls, past its peak: further
    # iterations fit the noise), then that count timed. The truth is read only to pick it.
    target = c.get("rl_target_psnr_interior")
    if target is not None:
        b = c["border"]

        def psnr_interior(a):
            d = a[b:-b, b:-b] - truth[b:-b, b:-b]
            return float(10.0 * np.log10(1.0 / np.mean(d * d)))

        sweep = []
        reached = None
        for n in c["rl_sweep"]:
            p = psnr_interior(richardson_lucy(y, psf, num_iter=n, clip=False))
            sweep.append([n, p])
            if p >= target:
                reached = n
                break
            if len(sweep) >= 2 and p < sweep[-2][1]:
                break
        n = reached if reached is not None else max(sweep, key=lambda q: q[1])[0]
        x, med, all_t, cpu = timed(lambda: richardson_lucy(y, psf, num_iter=n, clip=False),
                                   c.get("repeats_slow", r))
        path = os.path.join(out_dir, "sk_rl_equal.npy")
        np.save(path, x)
        res["rl_equal"] = {"target_psnr_interior_db": target, "reached": reached is not None,
                           "iterations": n, "sweep_iterations_psnr_interior_db": sweep,
                           "median_s": med, "times_s": all_t, "cpu_median_s": cpu,
                           "output": path}

    res["rl"] = []
    for n in c["rl_iterations"]:
        x, med, all_t, cpu = timed(lambda: richardson_lucy(y, psf, num_iter=n, clip=False), r)
        path = os.path.join(out_dir, f"sk_rl_{n}.npy")
        np.save(path, x)
        res["rl"].append({"iterations": n, "median_s": med, "times_s": all_t,
                          "cpu_median_s": cpu, "output": path})
    return res


def main():
    arg = sys.argv[1]
    if arg.lstrip().startswith("{"):
        params = json.loads(arg)
    else:
        with open(arg) as f:
            params = json.load(f)
    repeats = params.get("repeats", 5)
    out = {
        "skimage_version": skimage.__version__,
        "numpy_version": np.__version__,
        "scipy_version": scipy.__version__,
        "python": sys.version.split()[0],
        "calls": ["wiener(image, psf, balance, clip=False)",
                  "unsupervised_wiener(image, psf, clip=False, rng=seed)",
                  "richardson_lucy(image, psf, num_iter=n, clip=False)"],
        "cases": [run_case(c, repeats) for c in params["cases"]],
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
