#!/usr/bin/env python3
"""Peer solve of metafab's reference cell with grcwa (our own script; grcwa is not vendored).

Cell: substrate | post layer (disc of eps_post in eps_silica, sampled on a GRID x GRID grid,
grcwa's Fourier transform of the grid) | SiO2 cap | air. Normal incidence from the
substrate, s-polarised (E along y). Prints JSON on stdout: for every requested order count and
diameter, the zero-order transmitted power and the phase of the zero-order amplitude, and the
wall and CPU time per solve (numpy single-threaded is the caller's choice via OMP/OPENBLAS vars).

usage: grcwa_post.py --eps-post RE IM --eps-silica RE --wavelength UM --pitch UM
                     --height UM --cap UM --grid N --orders 25,49,... --diameters 0.08,...
"""
import argparse
import json
import time

import numpy as np
import grcwa


def solve(nG, d, a):
    obj = grcwa.obj(nG, [a.pitch, 0.0], [0.0, a.pitch], 1.0 / a.wavelength, 0.0, 0.0, verbose=0)
    eps_post = complex(a.eps_post[0], a.eps_post[1])
    obj.Add_LayerUniform(0.0, a.eps_silica)
    obj.Add_LayerGrid(a.height, a.grid, a.grid)
    obj.Add_LayerUniform(a.cap, a.eps_silica)
    obj.Add_LayerUniform(0.0, 1.0)
    obj.Init_Setup()
    # Cell-centred grid, disc at the centre (midpoint samples).
    u = (np.arange(a.grid) + 0.5) / a.grid - 0.5
    x, y = np.meshgrid(u * a.pitch, u * a.pitch, indexing="ij")
    ep = np.where(x * x + y * y < (0.5 * d) ** 2, eps_post, a.eps_silica + 0j)
    obj.GridLayer_geteps(ep.flatten())
    obj.MakeExcitationPlanewave(p_amp=0, p_phase=0, s_amp=1, s_phase=0, order=0)
    _, t = obj.RT_Solve(normalize=1, byorder=1)
    a_n, _ = obj.GetAmplitudes(obj.Layer_N - 1, 0.0)
    zero = int(np.argmin(np.abs(obj.G[:, 0]) + np.abs(obj.G[:, 1])))
    return obj.nG, float(np.real(t[zero])), complex(a_n[zero])


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--eps-post", nargs=2, type=float, required=True)
    p.add_argument("--eps-silica", type=float, required=True)
    p.add_argument("--wavelength", type=float, default=0.532)
    p.add_argument("--pitch", type=float, default=0.22)
    p.add_argument("--height", type=float, default=0.265)
    p.add_argument("--cap", type=float, default=0.735)
    p.add_argument("--grid", type=int, default=400)
    p.add_argument("--orders", default="25,49,81,121,169,225,289,361")
    p.add_argument("--diameters", default="0.08,0.13,0.18")
    a = p.parse_args()
    rows = []
    for n in [int(v) for v in a.orders.split(",")]:
        for d in [float(v) for v in a.diameters.split(",")]:
            t0 = time.perf_counter()
            c0 = time.process_time()
            n_actual, trans, amp = solve(n, d, a)
            secs = time.perf_counter() - t0
            cpu = time.process_time() - c0
            rows.append({
                "orders_requested": n,
                "orders": n_actual,
                "diameter_um": d,
                "transmission": trans,
                "phase_rad": float(np.angle(amp)),
                "seconds_per_solve": secs,
                "cpu_seconds_per_solve": cpu,
            })
    print(json.dumps({"code": "grcwa " + getattr(grcwa, "__version__", "?"), "grid": a.grid, "rows": rows}))


if __name__ == "__main__":
    main()
