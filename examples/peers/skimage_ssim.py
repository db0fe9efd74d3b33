"""scikit-image peer of metafab's SSIM and PSNR (src/restore/metrics/), for the golden file
tests/data/ssim_skimage.json that tests/restore.rs checks against.

Makes seeded, structured test images by a formula that tests/restore.rs repeats bit for bit
(splitmix64 noise, bars, a ramp, a 3 x 3 box blur; only +, -, *, / on doubles, so both sides
round identically), writes them as .npy into OUT_DIR, runs skimage's structural_similarity
with Wang et al.'s Gaussian window (and peak_signal_noise_ratio) and prints the golden JSON.
Usage: python skimage_ssim.py [OUT_DIR]  (venv outside the repository:
python3 -m venv /tmp/skv && /tmp/skv/bin/pip install scikit-image numpy).
"""
import json
import math
import os
import sys

import numpy as np
import skimage
from skimage.metrics import peak_signal_noise_ratio, structural_similarity

MASK = (1 << 64) - 1


class SplitMix64:
    def __init__(self, seed):
        self.state = seed & MASK

    def uniform(self):
        """A double in [0, 1): the top 53 bits of the next splitmix64 output."""
        self.state = (self.state + 0x9E3779B97F4A7C15) & MASK
        z = self.state
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK
        z ^= z >> 31
        return (z >> 11) * (1.0 / 9007199254740992.0)


def make_pair(h, w, seed, period):
    """Reference x (bars of `period` columns, a vertical ramp, noise) and distorted y (x box
    blurred 3 x 3 with clamped borders, scaled, offset, noise), both h rows x w columns."""
    rng = SplitMix64(seed)
    x = [[0.0] * w for _ in range(h)]
    for r in range(h):
        for c in range(w):
            bar = 1.0 if (c // period) % 2 == 0 else 0.0
            ramp = float(r * r) / float(h * h)
            x[r][c] = 0.15 + 0.5 * bar + 0.2 * ramp + 0.1 * rng.uniform()
    y = [[0.0] * w for _ in range(h)]
    for r in range(h):
        for c in range(w):
            s = 0.0
            for dr in (-1, 0, 1):
                for dc in (-1, 0, 1):
                    rr = min(max(r + dr, 0), h - 1)
                    cc = min(max(c + dc, 0), w - 1)
                    s += x[rr][cc]
            y[r][c] = 0.9 * (s / 9.0) + 0.05 + 0.08 * (rng.uniform() - 0.5)
    return np.array(x, dtype=np.float64), np.array(y, dtype=np.float64)


CALL = ("structural_similarity(x, y, gaussian_weights=True, sigma=1.5, "
        "use_sample_covariance=False, data_range=L)")


def ssim(x, y, data_range, **kw):
    return float(structural_similarity(x, y, gaussian_weights=True, sigma=1.5,
                                       use_sample_covariance=False, data_range=data_range,
                                       **kw))


def main():
    out_dir = sys.argv[1] if len(sys.argv) > 1 else "/tmp"
    gx, gy = make_pair(40, 56, 2004, 5)
    rgb = [make_pair(32, 36, 2004 + 10 * (c + 1), 3 + c) for c in range(3)]
    rx = np.stack([p[0] for p in rgb], axis=-1)
    ry = np.stack([p[1] for p in rgb], axis=-1)
    for name, a in [("gray_x", gx), ("gray_y", gy), ("rgb_x", rx), ("rgb_y", ry)]:
        np.save(os.path.join(out_dir, name + ".npy"), a)
    golden = {
        "about": "skimage SSIM and PSNR of the seeded images of examples/peers/skimage_ssim.py",
        "skimage_version": skimage.__version__,
        "numpy_version": np.__version__,
        "call": CALL,
        "rgb_call": CALL[:-1] + ", channel_axis=-1)",
        "gray": {
            "shape_rows_columns": list(gx.shape),
            "seed": 2004,
            "period": 5,
            "sum_x": math.fsum(gx.ravel()),
            "sum_y": math.fsum(gy.ravel()),
            "x_7_11": float(gx[7, 11]),
            "y_7_11": float(gy[7, 11]),
            "ssim": {str(L): ssim(gx, gy, L) for L in (1.0, 2.0)},
            "psnr_data_range_1": float(peak_signal_noise_ratio(gx, gy, data_range=1.0)),
        },
        "rgb": {
            "shape_rows_columns": [32, 36],
            "seeds": [2014, 2024, 2034],
            "periods": [3, 4, 5],
            "ssim_channels": [ssim(rx[..., c], ry[..., c], 1.0) for c in range(3)],
            "ssim_mean": ssim(rx, ry, 1.0, channel_axis=-1),
        },
    }
    print(json.dumps(golden, indent=2))


if __name__ == "__main__":
    main()
