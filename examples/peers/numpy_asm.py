"""numpy/scipy peer of metafab's back-simulation for one field (used by examples/bench_backsim.rs).

Same chain as src/backsim/engine.rs for one polarisation: hard-edged aperture (area-weighted
edge by a linear ramp), shifted band-limited ASM through the substrate, nearest-phase posts of
the design phase with the given complex table, shifted band-limited ASM through air gap, cover
glass and pixel gap, PSF window around the predicted image. scipy.fft with workers=2.
Usage: python numpy_asm.py CONFIG.json  -> prints JSON {time_s, psf_peak, psf_power}.
"""
import json
import sys
import time

import numpy as np
import scipy.fft as sfft


def transfer(n, pitch, wl, layers, offset, half):
    f = np.fft.fftfreq(n, d=pitch)
    fx, fy = np.meshgrid(f, f, indexing="xy")
    f2 = fx * fx + fy * fy
    ph = np.zeros_like(f2)
    s = np.zeros_like(f2)
    ok = np.ones(f2.shape, dtype=bool)
    for d, idx in layers:
        q = (idx / wl) ** 2 - f2
        ok &= q > 0
        qs = np.sqrt(np.where(q > 0, q, 1.0))
        ph += d * qs
        s += d / qs
    xg, yg = fx * s, fy * s
    ok &= (np.abs(xg - offset) <= half) & (np.abs(yg) <= half)
    h = np.exp(1j * 2 * np.pi * (ph + fx * offset))
    return np.where(ok, h, 0)


def main():
    c = json.load(open(sys.argv[1]))
    t0 = time.perf_counter()
    n, p, wl = c["n"], c["pitch_um"], c["wavelength_um"]
    k = (np.arange(n) - n // 2) * p
    x, y = np.meshgrid(k, k, indexing="xy")
    r = np.hypot(x, y)
    cover = np.clip((c["aperture_radius_um"] - r) / p + 0.5, 0, 1)
    u = cover * np.exp(1j * 2 * np.pi * c["sin_theta"] * x / wl)
    site_f = c["site_f"]
    xf = site_f * p
    h = transfer(n, p, wl, [(c["substrate_um"], c["n_substrate"])], xf, n * p - c["a_src"] - c["b_ms"])
    u = sfft.ifft2(sfft.fft2(u, workers=2) * h, workers=2)
    kb = int(np.floor(c["b_ms"] / p))
    mask = (np.abs(np.arange(n) - n // 2) <= kb)
    u *= mask[None, :] & mask[:, None]
    # posts
    xs = x + xf
    r2 = xs * xs + y * y
    a = np.array(c["phase_coefficients_rad"])
    uu = r2 / c["phase_norm_radius_um"] ** 2
    phi = np.zeros_like(uu)
    for ai in a[::-1]:
        phi = (phi + ai) * uu
    levels = np.array(c["post_phases_rad"])
    d = np.mod(phi[..., None] - levels[None, None, :], 2 * np.pi)
    d = np.minimum(d, 2 * np.pi - d)
    post = np.argmin(d, axis=-1)
    table = np.array([complex(re, im) for re, im in c["table"]])
    t = table[post]
    t[r2 > c["metasurface_radius_um"] ** 2] = 1.0
    u *= t
    off = c["image_site"] * p - xf
    h = transfer(n, p, wl, c["sensor_layers"], off, n * p - c["b_ms"] - c["b_psf"])
    u = sfft.ifft2(sfft.fft2(u, workers=2) * h, workers=2)
    kp = int(np.floor(c["b_psf"] / p))
    sl = slice(n // 2 - kp, n // 2 + kp + 1)
    psf = np.abs(u[sl, sl]) ** 2
    dt = time.perf_counter() - t0
    print(json.dumps({"time_s": dt, "psf_peak": float(psf.max()), "psf_power": float(psf.sum() * p * p)}))


if __name__ == "__main__":
    main()
