//! MTF measurements against exact answers: the slanted-edge e-SFR of a point-sampled
//! Gaussian-blurred edge against `exp(-2 pi^2 sigma^2 f^2)` and its MTF50 against
//! `sqrt(ln 2 / (2 pi^2 sigma^2))`, the same MTF for either polarity and for the transposed
//! (horizontal) edge, the Siemens-star fundamental of a sinusoidal star against `m pi / 4` and of
//! an unblurred area-coverage star against 1, and one-line errors that say what is allowed.

use metafab::restore::metrics::edge_mtf::{slanted_edge, EdgeMtf, Orientation, Roi};
use metafab::restore::metrics::star_mtf::{radii, siemens_star};
use metafab::restore::metrics::Plane;
use std::f64::consts::{PI, SQRT_2, TAU};

/// erf to 2e-15 absolute: the Maclaurin series below 2, the continued fraction of erfc
/// (`erfc x = exp(-x^2) / (sqrt(pi) (x + (1/2) / (x + 1 / (x + (3/2) / (x + ...)))))`, 200
/// terms) from 2, and 1 from 6 (erfc 6 = 2e-17).
fn erf(x: f64) -> f64 {
    if x < 0.0 {
        return -erf(-x);
    }
    if x < 2.0 {
        let (mut sum, mut term) = (0.0, x);
        for n in 0..100 {
            let t = term / (2 * n + 1) as f64;
            sum += t;
            if t.abs() <= 1e-17 * sum.abs() {
                break;
            }
            term *= -x * x / (n + 1) as f64;
        }
        return 2.0 / PI.sqrt() * sum;
    }
    if x >= 6.0 {
        return 1.0;
    }
    let mut f = x;
    for k in (1..=200).rev() {
        f = x + (k as f64 / 2.0) / f;
    }
    1.0 - (-x * x).exp() / (PI.sqrt() * f)
}

const W: usize = 100;
const H: usize = 120;
const ROI: Roi = Roi {
    x0: 10,
    y0: 10,
    width: 80,
    height: 100,
};

/// A `W` x `H` image of a straight edge through (50.3, 60.0) at `angle_deg` from vertical (its
/// column growing with the row), blurred by a Gaussian of `sigma` px and point-sampled at
/// the pixel centres: `0.1 + 0.8 * 0.5 (1 + erf(s d / (sqrt 2 sigma)))`, `d` the signed distance
/// to the line, `s` = +1 dark-to-bright left to right, -1 bright-to-dark.
fn edge(angle_deg: f64, sigma: f64, s: f64) -> Vec<f64> {
    let (sin, cos) = angle_deg.to_radians().sin_cos();
    (0..W * H)
        .map(|i| {
            let (x, y) = ((i % W) as f64, (i / W) as f64);
            let d = (x - 50.3) * cos - (y - 60.0) * sin;
            0.1 + 0.8 * 0.5 * (1.0 + erf(s * d / (SQRT_2 * sigma)))
        })
        .collect()
}

fn measure(data: &[f64], w: usize, h: usize, roi: Roi) -> EdgeMtf {
    slanted_edge(&Plane::new(data, w, h, "edge").unwrap(), roi).unwrap()
}

fn transpose(data: &[f64], w: usize, h: usize) -> Vec<f64> {
    (0..w * h).map(|i| data[(i % h) * w + i / h]).collect()
}

#[test]
fn erf_matches_tabulated_values() {
    for (x, want) in [
        (0.0, 0.0),
        (0.5, 0.520_499_877_813_046_5),
        (1.0, 0.842_700_792_949_714_9),
        (2.0, 0.995_322_265_018_952_7),
        (3.0, 0.999_977_909_503_001_4),
        (-1.5, -0.966_105_146_475_310_7),
    ] {
        assert!(
            (erf(x) - want).abs() < 2e-15,
            "erf({x}) = {} vs {want}",
            erf(x)
        );
    }
}

/// Measured: the largest |MTF - exp(-2 pi^2 sigma^2 f^2)| for f <= 0.5 c/px is 2.5e-3 at sigma
/// 1 and 3.3e-3 at sigma 1.5, MTF50 +0.13 % and +0.41 % (the bins' uncorrected quarter-pixel
/// box, `sinc(f / 4)`, lowers the curve by up to 1.9e-3; the LSF's Hamming window narrows the
/// LSF and raises it, most at sigma 1.5). Asserted at 0.02, MTF50 at 3 %.
#[test]
fn restore_mtf_edge_of_a_gaussian_blur_is_the_gaussian() {
    for sigma in [1.0, 1.5] {
        let m = measure(&edge(5.0, sigma, 1.0), W, H, ROI);
        assert_eq!(m.orientation, Orientation::Vertical);
        assert!((m.angle_deg - 5.0).abs() < 0.01, "angle {}", m.angle_deg);
        assert_eq!(m.mtf[0], 1.0);
        assert!(*m.frequencies.last().unwrap() >= 1.0);
        let mut worst: f64 = 0.0;
        for (f, v) in m.frequencies.iter().zip(&m.mtf) {
            if *f <= 0.5 {
                let want = (-2.0 * PI * PI * sigma * sigma * f * f).exp();
                worst = worst.max((v - want).abs());
            }
        }
        let want50 = (2f64.ln() / (2.0 * PI * PI * sigma * sigma)).sqrt();
        let got50 = m.mtf50.expect("the Gaussian falls below 0.5");
        let rel = got50 / want50 - 1.0;
        eprintln!(
            "sigma {sigma}: angle {:.4} deg, {} rows, max |MTF - Gaussian| (f <= 0.5) = {worst:.2e}, MTF50 {got50:.5} vs {want50:.5} ({:+.3} %)",
            m.angle_deg,
            m.rows_used,
            100.0 * rel
        );
        assert!(worst < 0.02, "sigma {sigma}: {worst}");
        assert!(rel.abs() < 0.03, "sigma {sigma}: MTF50 {got50} vs {want50}");
    }
}

#[test]
fn restore_mtf_edge_polarity_does_not_matter() {
    let up = measure(&edge(5.0, 1.2, 1.0), W, H, ROI);
    let down = measure(&edge(5.0, 1.2, -1.0), W, H, ROI);
    assert_eq!(up.frequencies.len(), down.frequencies.len());
    let worst = up
        .mtf
        .iter()
        .zip(&down.mtf)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    eprintln!("max |MTF(dark-to-bright) - MTF(bright-to-dark)| = {worst:.2e}");
    assert!(worst < 1e-9, "{worst}");
    assert!((up.angle_deg - down.angle_deg).abs() < 1e-9);
    assert!((up.mtf50.unwrap() - down.mtf50.unwrap()).abs() < 1e-9);
}

#[test]
fn restore_mtf_horizontal_edge_is_read_transposed() {
    let data = edge(-7.0, 1.0, 1.0);
    let vertical = measure(&data, W, H, ROI);
    let t = transpose(&data, W, H);
    let roi = Roi {
        x0: ROI.y0,
        y0: ROI.x0,
        width: ROI.height,
        height: ROI.width,
    };
    let horizontal = measure(&t, H, W, roi);
    assert_eq!(vertical.orientation, Orientation::Vertical);
    assert_eq!(horizontal.orientation, Orientation::Horizontal);
    assert!(
        (vertical.angle_deg + 7.0).abs() < 0.01,
        "{}",
        vertical.angle_deg
    );
    assert_eq!(vertical.mtf, horizontal.mtf);
    assert_eq!(vertical.angle_deg, horizontal.angle_deg);
}

#[test]
fn restore_mtf_edge_errors_say_what_is_allowed() {
    let data = edge(5.0, 1.0, 1.0);
    let p = Plane::new(&data, W, H, "edge").unwrap();
    let err = |roi: Roi, p: &Plane| slanted_edge(p, roi).unwrap_err().to_string();
    let outside = Roi { x0: 30, ..ROI };
    let e = err(outside, &p);
    assert!(
        e.contains("outside the 100 x 120 image") && e.contains("allowed"),
        "{e}"
    );
    let e = err(Roi { width: 0, ..ROI }, &p);
    assert!(e.contains("allowed: a non-empty ROI"), "{e}");
    let e = err(Roi { height: 15, ..ROI }, &p);
    assert!(e.contains("allowed: at least 20 along"), "{e}");
    let flat = vec![0.5; W * H];
    let e = err(ROI, &Plane::new(&flat, W, H, "flat").unwrap());
    assert!(
        e.contains("no edge found") && e.contains("allowed: at least 0.02"),
        "{e}"
    );
    for angle in [0.0, 30.0] {
        let steep = edge(angle, 1.0, 1.0);
        let e = err(ROI, &Plane::new(&steep, W, H, "edge").unwrap());
        assert!(e.contains("allowed: 2 to 20 deg"), "{angle}: {e}");
    }
    // An edge 2 px from the ROI's side.
    let e = err(
        Roi {
            x0: 44,
            width: 46,
            ..ROI
        },
        &p,
    );
    assert!(e.contains("allowed: at least 4 px"), "{e}");
    for e in [
        err(outside, &p),
        err(ROI, &Plane::new(&flat, W, H, "f").unwrap()),
    ] {
        assert!(!e.contains('\n'), "{e}");
    }
}

const S: usize = 321;
const CENTRE: (f64, f64) = (160.3, 159.6);

/// A `S` x `S` image of `0.5 + 0.5 m cos(cycles theta)` about `CENTRE`.
fn sinusoidal_star(cycles: usize, m: f64) -> Vec<f64> {
    (0..S * S)
        .map(|i| {
            let (x, y) = ((i % S) as f64 - CENTRE.0, (i / S) as f64 - CENTRE.1);
            0.5 + 0.5 * m * (cycles as f64 * y.atan2(x)).cos()
        })
        .collect()
}

/// The fundamental of `0.5 (1 + m cos)` has modulation `m`, the square wave's `4 / pi`: the
/// star gives `m pi / 4`, less bilinear sampling's `(2 pi f)^2 / 12` (relative). Measured: within
/// 5.3e-4 of `m pi / 4` where f <= 0.016 c/px (asserted at 1e-3), and within 6.3e-6 of
/// `m pi / 4 (1 - (2 pi f)^2 / 12)` up to 0.032 c/px (asserted at 2e-5).
#[test]
fn restore_mtf_sinusoidal_star_gives_m_pi_over_4() {
    let cycles = 8;
    for m in [0.8, 0.3] {
        let data = sinusoidal_star(cycles, m);
        let p = Plane::new(&data, S, S, "star").unwrap();
        let rs = radii(40.0, 155.0, 24).unwrap();
        let star = siemens_star(&p, CENTRE, cycles, &rs).unwrap();
        assert_eq!(star.points.len(), rs.len());
        let want = m * PI / 4.0;
        let mut worst_fine: f64 = 0.0;
        let mut worst_model: f64 = 0.0;
        for w in star.points.windows(2) {
            assert!(w[0].frequency < w[1].frequency);
        }
        for pt in &star.points {
            assert!((pt.frequency - cycles as f64 / (TAU * pt.radius)).abs() < 1e-15);
            let err = (pt.modulation - want).abs();
            if pt.frequency <= 0.016 {
                worst_fine = worst_fine.max(err);
            }
            let omega = TAU * pt.frequency;
            let model = want * (1.0 - omega * omega / 12.0);
            worst_model = worst_model.max((pt.modulation - model).abs());
        }
        eprintln!(
            "m {m}: max |star - m pi/4| (f <= 0.016) = {worst_fine:.2e}; max |star - m pi/4 (1 - (2 pi f)^2/12)| (f <= {:.4}) = {worst_model:.2e}",
            star.points.last().unwrap().frequency
        );
        assert!(worst_fine < 1e-3, "m {m}: {worst_fine}");
        assert!(worst_model < 2e-5, "m {m}: {worst_model}");
        assert_eq!(star.mtf50, None);
    }
}

/// An unblurred star drawn by area coverage (16 x 16 points a pixel): the pixel's box
/// (`1 - pi^2 f^2 / 6`) and bilinear sampling (`1 - pi^2 f^2 / 3`) leave `1 - pi^2 f^2 / 2`,
/// 0.998 at 0.02 c/px. Measured: within 2.5e-3 of 1 and 8.2e-4 of `1 - pi^2 f^2 / 2` for
/// f <= 0.02 c/px; asserted within 5e-3 of 1.
#[test]
fn restore_mtf_unblurred_square_star_gives_one() {
    let cycles = 12;
    let n = 16;
    let data: Vec<f64> = (0..S * S)
        .map(|i| {
            let (px, py) = ((i % S) as f64, (i / S) as f64);
            let mut bright = 0;
            for a in 0..n {
                for b in 0..n {
                    let x = px - 0.5 + (a as f64 + 0.5) / n as f64 - CENTRE.0;
                    let y = py - 0.5 + (b as f64 + 0.5) / n as f64 - CENTRE.1;
                    if (cycles as f64 * y.atan2(x)).cos() >= 0.0 {
                        bright += 1;
                    }
                }
            }
            0.05 + 0.9 * bright as f64 / (n * n) as f64
        })
        .collect();
    let p = Plane::new(&data, S, S, "star").unwrap();
    let rs = radii(100.0, 155.0, 12).unwrap();
    let star = siemens_star(&p, CENTRE, cycles, &rs).unwrap();
    // The star spans 0.05 to 0.95: its modulation is 0.9 / 1.0 of a 0-to-1 square wave's.
    let scale = 1.0 / 0.9;
    let mut worst: f64 = 0.0;
    let mut worst_model: f64 = 0.0;
    for pt in &star.points {
        let f = pt.frequency;
        assert!(f <= 0.02);
        let m = pt.modulation * scale;
        worst = worst.max((m - 1.0).abs());
        worst_model = worst_model.max((m - (1.0 - PI * PI * f * f / 2.0)).abs());
    }
    eprintln!(
        "square star: max |M - 1| = {worst:.2e}, max |M - (1 - pi^2 f^2 / 2)| = {worst_model:.2e}"
    );
    assert!(worst < 5e-3, "{worst}");
}

#[test]
fn restore_mtf_star_errors_say_what_is_allowed() {
    let data = sinusoidal_star(8, 0.5);
    let p = Plane::new(&data, S, S, "star").unwrap();
    let err = |c: (f64, f64), cycles: usize, r: &[f64]| {
        siemens_star(&p, c, cycles, r).unwrap_err().to_string()
    };
    let e = err(CENTRE, 8, &[100.0, 161.0]);
    assert!(
        e.contains("leaves the 321 x 321 image") && e.contains("allowed"),
        "{e}"
    );
    let e = err((20.0, 160.0), 8, &[25.0]);
    assert!(e.contains("leaves the 321 x 321 image"), "{e}");
    let e = err(CENTRE, 8, &[4.0]);
    assert!(e.contains("allowed: at least 4"), "{e}");
    let e = err(CENTRE, 0, &[50.0]);
    assert!(e.contains("allowed: at least 1"), "{e}");
    let e = err(CENTRE, 8, &[]);
    assert!(e.contains("allowed: at least one"), "{e}");
    let e = err(CENTRE, 8, &[f64::NAN]);
    assert!(e.contains("allowed"), "{e}");
    let dark = vec![0.0; S * S];
    let d = Plane::new(&dark, S, S, "dark").unwrap();
    let e = siemens_star(&d, CENTRE, 8, &[50.0])
        .unwrap_err()
        .to_string();
    assert!(e.contains("positive mean"), "{e}");
}
