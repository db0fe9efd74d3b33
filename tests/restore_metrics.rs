//! Image-quality metrics against known answers: SSIM against scikit-image on seeded images
//! (golden `tests/data/ssim_skimage.json` from `examples/peers/skimage_ssim.py`, no Python
//! needed here), SSIM of a single window and of constants in closed form, PSNR of a constant
//! offset, Michelson contrast of a sinusoid, CIEDE2000 on the published test pairs of Sharma,
//! Wu and Dalal (2005), and the mean colour error over patches.

use metafab::restore::metrics::ciede2000::delta_e00;
use metafab::restore::metrics::contrast::{michelson, Bars, Window};
use metafab::restore::metrics::lab::{lab, Lab};
use metafab::restore::metrics::patches::{patch_delta_e, Rect, Whites};
use metafab::restore::metrics::psnr::psnr;
use metafab::restore::metrics::ssim::{ssim, ssim_rgb, K1, K2, SIGMA};
use metafab::restore::metrics::{Plane, Rgb};

/// The splitmix64 stream of `examples/peers/skimage_ssim.py`.
struct SplitMix64(u64);

impl SplitMix64 {
    fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 * (1.0 / 9007199254740992.0)
    }
}

/// `make_pair` of the Python script, row-major (h rows of w): the same operations in the
/// same order, so the same doubles.
fn make_pair(h: usize, w: usize, seed: u64, period: usize) -> (Vec<f64>, Vec<f64>) {
    let mut rng = SplitMix64(seed);
    let mut x = vec![0.0; h * w];
    for r in 0..h {
        for c in 0..w {
            let bar = if (c / period) % 2 == 0 { 1.0 } else { 0.0 };
            let ramp = (r * r) as f64 / (h * h) as f64;
            x[r * w + c] = 0.15 + 0.5 * bar + 0.2 * ramp + 0.1 * rng.uniform();
        }
    }
    let mut y = vec![0.0; h * w];
    for r in 0..h {
        for c in 0..w {
            let mut s = 0.0;
            for dr in [-1i64, 0, 1] {
                for dc in [-1i64, 0, 1] {
                    let rr = (r as i64 + dr).clamp(0, h as i64 - 1) as usize;
                    let cc = (c as i64 + dc).clamp(0, w as i64 - 1) as usize;
                    s += x[rr * w + cc];
                }
            }
            y[r * w + c] = 0.9 * (s / 9.0) + 0.05 + 0.08 * (rng.uniform() - 0.5);
        }
    }
    (x, y)
}

fn golden() -> serde_json::Value {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/ssim_skimage.json");
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn num(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap()
}

#[test]
fn seeded_images_are_the_python_scripts_bit_for_bit() {
    let g = golden();
    let (x, y) = make_pair(40, 56, 2004, 5);
    assert_eq!(x[7 * 56 + 11], num(&g["gray"]["x_7_11"]));
    assert_eq!(y[7 * 56 + 11], num(&g["gray"]["y_7_11"]));
    let (sx, sy): (f64, f64) = (x.iter().sum(), y.iter().sum());
    assert!((sx / num(&g["gray"]["sum_x"]) - 1.0).abs() < 1e-13);
    assert!((sy / num(&g["gray"]["sum_y"]) - 1.0).abs() < 1e-13);
}

/// Measured against scikit-image 0.26.0 (numpy 2.4.6): the largest difference over the
/// grey pair at L = 1 and 2 and the three colour channels and their mean is 1.4e-15 (same
/// positions, same window; only the order of the sums differs). Asserted at 1e-4.
#[test]
fn ssim_matches_scikit_image_on_seeded_images() {
    let g = golden();
    let (x, y) = make_pair(40, 56, 2004, 5);
    let px = Plane::new(&x, 56, 40, "x").unwrap();
    let py = Plane::new(&y, 56, 40, "y").unwrap();
    let mut worst: f64 = 0.0;
    for l in [1.0, 2.0] {
        let want = num(&g["gray"]["ssim"][format!("{l:.1}")]);
        let got = ssim(&px, &py, l).unwrap();
        worst = worst.max((got - want).abs());
    }
    let pairs: Vec<_> = (0..3)
        .map(|c| make_pair(32, 36, 2004 + 10 * (c as u64 + 1), 3 + c))
        .collect();
    let rx = Rgb::new([&pairs[0].0, &pairs[1].0, &pairs[2].0], 36, 32, "x").unwrap();
    let ry = Rgb::new([&pairs[0].1, &pairs[1].1, &pairs[2].1], 36, 32, "y").unwrap();
    let s = ssim_rgb(&rx, &ry, 1.0).unwrap();
    for c in 0..3 {
        worst = worst.max((s.channels[c] - num(&g["rgb"]["ssim_channels"][c])).abs());
    }
    worst = worst.max((s.mean - num(&g["rgb"]["ssim_mean"])).abs());
    eprintln!("largest |SSIM - skimage| = {worst:.3e}");
    assert!(worst < 1e-4, "{worst}");
}

/// Measured: differs from scikit-image's `peak_signal_noise_ratio` by 3.6e-15 dB.
#[test]
fn psnr_matches_scikit_image_on_seeded_images() {
    let g = golden();
    let (x, y) = make_pair(40, 56, 2004, 5);
    let px = Plane::new(&x, 56, 40, "x").unwrap();
    let py = Plane::new(&y, 56, 40, "y").unwrap();
    let d = psnr(&py, &px, 1.0).unwrap() - num(&g["gray"]["psnr_data_range_1"]);
    eprintln!("|PSNR - skimage| = {:.3e} dB", d.abs());
    assert!(d.abs() < 1e-9, "{d}");
}

/// One 11 x 11 pair: the valid region is the single centre position, whose SSIM follows from
/// the window-weighted moments written out here with the 2-D Gaussian directly.
#[test]
fn ssim_of_a_single_window_is_the_closed_form() {
    let n = 11;
    let x: Vec<f64> = (0..n * n)
        .map(|i| 0.3 + 0.4 * (((i % n) / 2) % 2) as f64 + 0.002 * (i / n) as f64)
        .collect();
    let y: Vec<f64> = x
        .iter()
        .enumerate()
        .map(|(i, v)| 0.8 * v + 0.05 + 0.03 * ((i * 7919 % 13) as f64 / 13.0))
        .collect();
    let mut w: Vec<f64> = (0..n * n)
        .map(|i| {
            let (r, c) = ((i / n) as f64 - 5.0, (i % n) as f64 - 5.0);
            (-(r * r + c * c) / (2.0 * SIGMA * SIGMA)).exp()
        })
        .collect();
    let total: f64 = w.iter().sum();
    w.iter_mut().for_each(|v| *v /= total);
    let e = |f: &dyn Fn(usize) -> f64| (0..n * n).map(|i| w[i] * f(i)).sum::<f64>();
    let (mx, my) = (e(&|i| x[i]), e(&|i| y[i]));
    let vx = e(&|i| (x[i] - mx) * (x[i] - mx));
    let vy = e(&|i| (y[i] - my) * (y[i] - my));
    let cxy = e(&|i| (x[i] - mx) * (y[i] - my));
    for l in [1.0, 0.5] {
        let (c1, c2) = ((K1 * l) * (K1 * l), (K2 * l) * (K2 * l));
        let want =
            (2.0 * mx * my + c1) * (2.0 * cxy + c2) / ((mx * mx + my * my + c1) * (vx + vy + c2));
        let px = Plane::new(&x, n, n, "x").unwrap();
        let py = Plane::new(&y, n, n, "y").unwrap();
        let got = ssim(&px, &py, l).unwrap();
        assert!((got - want).abs() < 1e-12, "L {l}: {got} vs {want}");
        assert!(want < 0.999, "the case must not be trivial: {want}");
    }
}

#[test]
fn ssim_of_constants_is_the_luminance_term() {
    for (a, b, l) in [
        (0.2, 0.5, 1.0),
        (0.9, 0.1, 1.0),
        (10.0, 12.0, 255.0),
        (0.0, 0.3, 1.0),
    ] {
        let (x, y) = (vec![a; 15 * 13], vec![b; 15 * 13]);
        let px = Plane::new(&x, 15, 13, "x").unwrap();
        let py = Plane::new(&y, 15, 13, "y").unwrap();
        let c1 = (K1 * l) * (K1 * l);
        let want = (2.0 * a * b + c1) / (a * a + b * b + c1);
        let got = ssim(&px, &py, l).unwrap();
        assert!((got - want).abs() < 1e-12, "{a} {b}: {got} vs {want}");
    }
}

#[test]
fn michelson_of_a_sinusoid_is_b_over_a() {
    // a + b cos(2 pi x / 8): samples at multiples of 4 hit the crests and troughs exactly.
    let n = 33;
    for (a, b) in [(1.0, 0.5), (0.3, 0.3), (2.0, 0.02)] {
        let along_x: Vec<f64> = (0..n * n)
            .map(|i| a + b * (std::f64::consts::TAU * (i % n) as f64 / 8.0).cos())
            .collect();
        let along_y: Vec<f64> = (0..n * n)
            .map(|i| a + b * (std::f64::consts::TAU * (i / n) as f64 / 8.0).cos())
            .collect();
        let w = Window {
            column: 16,
            row: 16,
            half: 8,
        };
        let px = Plane::new(&along_x, n, n, "x").unwrap();
        let py = Plane::new(&along_y, n, n, "y").unwrap();
        let cv = michelson(&px, w, Bars::Vertical).unwrap();
        let ch = michelson(&py, w, Bars::Horizontal).unwrap();
        assert!((cv - b / a).abs() < 1e-12, "{cv} vs {}", b / a);
        assert!((ch - b / a).abs() < 1e-12, "{ch} vs {}", b / a);
        // Across the bars the profile is flat.
        assert!(michelson(&px, w, Bars::Horizontal).unwrap() < 1e-12);
    }
}

/// Sharma, Wu and Dalal (2005), Table 1: (L1, a1, b1), (L2, a2, b2), Delta E00 to 4 places.
const SHARMA: [([f64; 3], [f64; 3], f64); 34] = [
    ([50.0, 2.6772, -79.7751], [50.0, 0.0, -82.7485], 2.0425),
    ([50.0, 3.1571, -77.2803], [50.0, 0.0, -82.7485], 2.8615),
    ([50.0, 2.8361, -74.0200], [50.0, 0.0, -82.7485], 3.4412),
    ([50.0, -1.3802, -84.2814], [50.0, 0.0, -82.7485], 1.0000),
    ([50.0, -1.1848, -84.8006], [50.0, 0.0, -82.7485], 1.0000),
    ([50.0, -0.9009, -85.5211], [50.0, 0.0, -82.7485], 1.0000),
    ([50.0, 0.0, 0.0], [50.0, -1.0, 2.0], 2.3669),
    ([50.0, -1.0, 2.0], [50.0, 0.0, 0.0], 2.3669),
    ([50.0, 2.4900, -0.0010], [50.0, -2.4900, 0.0009], 7.1792),
    ([50.0, 2.4900, -0.0010], [50.0, -2.4900, 0.0010], 7.1792),
    ([50.0, 2.4900, -0.0010], [50.0, -2.4900, 0.0011], 7.2195),
    ([50.0, 2.4900, -0.0010], [50.0, -2.4900, 0.0012], 7.2195),
    ([50.0, -0.0010, 2.4900], [50.0, 0.0009, -2.4900], 4.8045),
    ([50.0, -0.0010, 2.4900], [50.0, 0.0010, -2.4900], 4.8045),
    ([50.0, -0.0010, 2.4900], [50.0, 0.0011, -2.4900], 4.7461),
    ([50.0, 2.5000, 0.0], [50.0, 0.0, -2.5000], 4.3065),
    ([50.0, 2.5000, 0.0], [73.0, 25.0, -18.0], 27.1492),
    ([50.0, 2.5000, 0.0], [61.0, -5.0, 29.0], 22.8977),
    ([50.0, 2.5000, 0.0], [56.0, -27.0, -3.0], 31.9030),
    ([50.0, 2.5000, 0.0], [58.0, 24.0, 15.0], 19.4535),
    ([50.0, 2.5000, 0.0], [50.0, 3.1736, 0.5854], 1.0000),
    ([50.0, 2.5000, 0.0], [50.0, 3.2972, 0.0], 1.0000),
    ([50.0, 2.5000, 0.0], [50.0, 1.8634, 0.5757], 1.0000),
    ([50.0, 2.5000, 0.0], [50.0, 3.2592, 0.3350], 1.0000),
    (
        [60.2574, -34.0099, 36.2677],
        [60.4626, -34.1751, 39.4387],
        1.2644,
    ),
    (
        [63.0109, -31.0961, -5.8663],
        [62.8187, -29.7946, -4.0864],
        1.2630,
    ),
    (
        [61.2901, 3.7196, -5.3901],
        [61.4292, 2.2480, -4.9620],
        1.8731,
    ),
    (
        [35.0831, -44.1164, 3.7933],
        [35.0232, -40.0716, 1.5901],
        1.8645,
    ),
    (
        [22.7233, 20.0904, -46.6940],
        [23.0331, 14.9730, -42.5619],
        2.0373,
    ),
    (
        [36.4612, 47.8580, 18.3852],
        [36.2715, 50.5065, 21.2231],
        1.4146,
    ),
    (
        [90.8027, -2.0831, 1.4410],
        [91.1528, -1.6435, 0.0447],
        1.4441,
    ),
    (
        [90.9257, -0.5406, -0.9208],
        [88.6381, -0.8985, -0.7239],
        1.5381,
    ),
    (
        [6.7747, -0.2908, -2.4247],
        [5.8714, -0.0985, -2.2286],
        0.6377,
    ),
    (
        [2.0776, 0.0795, -1.1350],
        [0.9033, -0.0636, -0.5514],
        0.9082,
    ),
];

fn to_lab(v: [f64; 3]) -> Lab {
    Lab {
        l: v[0],
        a: v[1],
        b: v[2],
    }
}

/// All 34 pairs to 1e-4 (the table's values are rounded to 4 places; the largest measured
/// difference is 4.95e-5, within that rounding), in both orders.
#[test]
fn ciede2000_matches_sharma_wu_dalal_table_1() {
    let mut worst: f64 = 0.0;
    for (i, (x, y, want)) in SHARMA.iter().enumerate() {
        let (x, y) = (to_lab(*x), to_lab(*y));
        let (xy, yx) = (delta_e00(x, y), delta_e00(y, x));
        assert!((xy - want).abs() < 1e-4, "pair {}: {xy} vs {want}", i + 1);
        assert_eq!(xy, yx, "pair {} not symmetric", i + 1);
        assert_eq!(delta_e00(x, x), 0.0);
        worst = worst.max((xy - want).abs());
    }
    eprintln!("largest |dE00 - Sharma et al.| = {worst:.2e}");
}

#[test]
fn patch_colour_error_is_the_ciede2000_of_patch_means() {
    // Two patches on a 12 x 8 image: a grey on the left, a red on the right.
    let (w, h) = (12, 8);
    let paint = |left: [f64; 3], right: [f64; 3]| -> [Vec<f64>; 3] {
        std::array::from_fn(|c| {
            (0..w * h)
                .map(|i| if i % w < 6 { left[c] } else { right[c] })
                .collect()
        })
    };
    let patches = [
        Rect {
            column: 1,
            row: 1,
            width: 4,
            height: 6,
        },
        Rect {
            column: 7,
            row: 2,
            width: 4,
            height: 4,
        },
    ];
    let reference = paint([0.18; 3], [0.6, 0.1, 0.05]);
    // The image is exposed at twice the reference's level: with its white stated as twice
    // the reference's, the colours agree.
    let image = paint([0.36; 3], [1.2, 0.2, 0.1]);
    let rr = Rgb::square(&reference, w, "reference");
    assert!(rr.is_err(), "a 12 x 8 image is not square");
    let rr = Rgb::new([&reference[0], &reference[1], &reference[2]], w, h, "r").unwrap();
    let ri = Rgb::new([&image[0], &image[1], &image[2]], w, h, "i").unwrap();
    let whites = Whites {
        image: [2.0; 3],
        reference: [1.0; 3],
    };
    let same = patch_delta_e(&ri, &rr, whites, &patches).unwrap();
    assert!(same.mean < 1e-12, "{same:?}");
    // Stated at the same white, the image is brighter: each patch's error is the CIEDE2000
    // of the two colours, and the mean is their mean.
    let one = Whites {
        image: [1.0; 3],
        reference: [1.0; 3],
    };
    let got = patch_delta_e(&ri, &rr, one, &patches).unwrap();
    let grey = delta_e00(lab([0.36; 3], [1.0; 3]), lab([0.18; 3], [1.0; 3]));
    let red = delta_e00(
        lab([1.2, 0.2, 0.1], [1.0; 3]),
        lab([0.6, 0.1, 0.05], [1.0; 3]),
    );
    assert!((got.delta_e00[0] - grey).abs() < 1e-12);
    assert!((got.delta_e00[1] - red).abs() < 1e-12);
    assert!((got.mean - 0.5 * (grey + red)).abs() < 1e-12);
    assert!(grey > 5.0 && red > 5.0, "{grey} {red}");
}
