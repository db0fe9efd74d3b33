//! Restoration against exact answers. Wiener: the noiseless inverse recovers a scene made of
//! frequencies where the MTF is above 0.1; on a synthetic stationary Gaussian scene with white
//! noise, the Wiener filter with the true spectra reaches its closed-form mean square error and
//! beats the same filter with its regularisation halved or doubled (the MMSE property).
//! Richardson-Lucy: keeps the flux and never lowers the Poisson likelihood; the discrepancy
//! principle stops it at the noise level without looking at the scene. The blur and its
//! adjoint are the direct periodic sums on even and odd grids.

use metafab::restore::wiener::Wiener;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

const S: usize = 64;

/// A normalised Gaussian kernel of RMS width `sigma` samples, `side` a side.
fn gaussian(side: usize, sigma: f64) -> Vec<f64> {
    let h = (side / 2) as f64;
    let mut k: Vec<f64> = (0..side * side)
        .map(|i| {
            let (x, y) = ((i % side) as f64 - h, (i / side) as f64 - h);
            (-(x * x + y * y) / (2.0 * sigma * sigma)).exp()
        })
        .collect();
    let t: f64 = k.iter().sum();
    k.iter_mut().for_each(|v| *v /= t);
    k
}

/// Circular convolution by the direct sum (independent of the FFT under test).
fn convolve(x: &[f64], k: &[f64], side: usize) -> Vec<f64> {
    let h = (side / 2) as isize;
    let mut y = vec![0.0; S * S];
    for j in 0..S {
        for i in 0..S {
            let mut a = 0.0;
            for ky in 0..side {
                for kx in 0..side {
                    let xi = (i as isize - (kx as isize - h)).rem_euclid(S as isize) as usize;
                    let yj = (j as isize - (ky as isize - h)).rem_euclid(S as isize) as usize;
                    a += k[ky * side + kx] * x[yj * S + xi];
                }
            }
            y[j * S + i] = a;
        }
    }
    y
}

#[test]
fn noiseless_inverse_recovers_the_scene_where_the_mtf_is_above_a_tenth() {
    let k = gaussian(9, 1.2);
    let w = Wiener::new(&k, 9, S).unwrap();
    let dc = w.spectrum()[0].norm();
    let mtf = |kx: usize, ky: usize| w.spectrum()[kx * S + ky].norm() / dc;
    // Cosines at frequencies (cycles per 64 samples) where the MTF is above 0.1, and one where
    // it is not (the inverse leaves that one out).
    let inside = [(0usize, 0usize), (3, 1), (5, 4), (0, 7), (9, 2)];
    for &(a, b) in &inside {
        assert!(mtf(a, b) > 0.1, "MTF {} at ({a}, {b})", mtf(a, b));
    }
    let outside = (20usize, 13usize);
    assert!(mtf(outside.0, outside.1) < 0.1);
    let wave = |fx: usize, fy: usize, i: usize| {
        let (x, y) = ((i % S) as f64, (i / S) as f64);
        (std::f64::consts::TAU * (fx as f64 * x + fy as f64 * y) / S as f64).cos()
    };
    let scene: Vec<f64> = (0..S * S)
        .map(|i| inside.iter().map(|&(a, b)| wave(a, b, i)).sum::<f64>())
        .collect();
    let y = convolve(&scene, &k, 9);
    let x = w.inverse_band(&y, 0.1).unwrap();
    let peak = scene.iter().fold(0.0f64, |a, &b| a.max(b.abs()));
    let worst = x
        .iter()
        .zip(&scene)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    eprintln!("noiseless inverse: worst error {worst:.2e} of peak {peak}");
    assert!(worst <= 1e-3 * peak, "recovered to {worst:e} of {peak}");
    // The frequency the blur took (MTF below 0.1) is not recovered: it stays out.
    let with: Vec<f64> = (0..S * S)
        .map(|i| scene[i] + wave(outside.0, outside.1, i))
        .collect();
    let x2 = w.inverse_band(&convolve(&with, &k, 9), 0.1).unwrap();
    let worst = x2
        .iter()
        .zip(&scene)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(worst <= 1e-3 * peak, "the cut frequency leaked: {worst:e}");
}

#[test]
fn wiener_with_the_true_spectra_is_the_mmse_estimate_of_a_gaussian_scene() {
    // Scene: white Gaussian noise shaped by a Gaussian filter g, so its spectral density is
    // |G(f)|^2 exactly (the DFT of the discrete g). Blur h, white noise of variance s2.
    let g = gaussian(15, 2.0);
    let gw = Wiener::new(&g, 15, S).unwrap();
    let idx = |f: f64| ((f * S as f64).round() as isize).rem_euclid(S as isize) as usize;
    let psd = |fx: f64, fy: f64| gw.spectrum()[idx(fx) * S + idx(fy)].norm_sqr();
    let h = gaussian(9, 1.5);
    let w = Wiener::new(&h, 9, S).unwrap();
    let s2 = 1e-4;
    let want = w.mse(s2, &psd);
    let mut rng = rand::rngs::StdRng::seed_from_u64(2026);
    let unit = Normal::new(0.0, 1.0).unwrap();
    let (mut true_mse, mut half, mut double) = (0.0, 0.0, 0.0);
    let m = 40;
    for _ in 0..m {
        let white: Vec<f64> = (0..S * S).map(|_| unit.sample(&mut rng)).collect();
        let x = convolve(&white, &g, 15);
        let mut y = convolve(&x, &h, 9);
        for v in &mut y {
            *v += s2.sqrt() * unit.sample(&mut rng);
        }
        let err = |est: Vec<f64>| {
            est.iter()
                .zip(&x)
                .map(|(a, b)| (a - b) * (a - b))
                .sum::<f64>()
                / (S * S) as f64
        };
        true_mse += err(w.apply(&y, s2, &psd).unwrap()) / m as f64;
        half += err(w.apply(&y, 0.5 * s2, &psd).unwrap()) / m as f64;
        double += err(w.apply(&y, 2.0 * s2, &psd).unwrap()) / m as f64;
    }
    eprintln!(
        "MSE: closed form {want:.4e}, empirical {true_mse:.4e}; regularisation x0.5 {half:.4e}, x2 {double:.4e}"
    );
    // 40 realisations of 4096 samples (correlated over a few samples): the empirical MSE is
    // within a few per cent of its expectation.
    assert!(
        (true_mse / want - 1.0).abs() < 0.05,
        "empirical {true_mse:e} vs closed form {want:e}"
    );
    assert!(
        half > true_mse && double > true_mse,
        "MMSE: {true_mse:e} vs half {half:e}, double {double:e}"
    );
    // And the signal is far above the error: the test measures the filter, not noise alone.
    let var: f64 = (0..S * S)
        .map(|i| {
            let (fx, fy) = (
                metafab::restore::wiener::frequency(i / S, S),
                metafab::restore::wiener::frequency(i % S, S),
            );
            psd(fx, fy)
        })
        .sum::<f64>()
        / (S * S) as f64;
    assert!(want < 0.5 * var, "MSE {want:e} vs scene variance {var:e}");
}

/// The blur and its adjoint (the real-to-complex path: two rows per complex FFT, half the
/// spectrum) against the direct periodic sums, with a kernel that is not symmetric, on even
/// and odd grids (odd: a row left alone, no Nyquist column).
#[test]
fn convolution_and_its_adjoint_are_the_direct_sums_on_even_and_odd_grids() {
    use metafab::restore::rl::{Blur, Convolution};
    let side = 5;
    let k: Vec<f64> = (0..side * side)
        .map(|i| 1.0 + (i as f64 * 0.61).sin() + 0.3 * (i % side) as f64)
        .collect();
    for s in [6usize, 7, 15, 16] {
        let x: Vec<f64> = (0..s * s).map(|i| (i as f64 * 0.37).cos() + 0.5).collect();
        let c = Convolution::new(&k, side, s).unwrap();
        let (fwd, adj) = (c.forward(&x), c.adjoint(&x));
        let h = (side / 2) as isize;
        let at = |v: isize| v.rem_euclid(s as isize) as usize;
        let mut worst = 0.0f64;
        for j in 0..s as isize {
            for i in 0..s as isize {
                let (mut a, mut b) = (0.0, 0.0);
                for ky in 0..side as isize {
                    for kx in 0..side as isize {
                        let w = k[ky as usize * side + kx as usize];
                        a += w * x[at(j - (ky - h)) * s + at(i - (kx - h))];
                        b += w * x[at(j + (ky - h)) * s + at(i + (kx - h))];
                    }
                }
                let n = j as usize * s + i as usize;
                worst = worst.max((fwd[n] - a).abs()).max((adj[n] - b).abs());
            }
        }
        assert!(worst < 1e-12, "{s} x {s}: worst {worst:e}");
    }
}

/// The single-precision transforms against the same direct sums: their rounding is that of
/// f32 (eps 6e-8) grown by about log2 S per transform, so 1e-5 of the values' scale holds
/// with room; the f64 plan on the same case stays at 1e-12 (the test above).
#[test]
fn single_precision_convolution_is_the_direct_sum_to_f32_rounding() {
    use metafab::restore::rl::{Blur, Convolution};
    use metafab::restore::wiener::Precision;
    let side = 5;
    let k: Vec<f64> = (0..side * side)
        .map(|i| 1.0 + (i as f64 * 0.61).sin() + 0.3 * (i % side) as f64)
        .collect();
    for s in [7usize, 16, 64] {
        let x: Vec<f64> = (0..s * s).map(|i| (i as f64 * 0.37).cos() + 0.5).collect();
        let c = Convolution::with_precision(&k, side, s, Precision::F32).unwrap();
        let (fwd, adj) = (c.forward(&x), c.adjoint(&x));
        let h = (side / 2) as isize;
        let at = |v: isize| v.rem_euclid(s as isize) as usize;
        let (mut worst, mut scale) = (0.0f64, 0.0f64);
        for j in 0..s as isize {
            for i in 0..s as isize {
                let (mut a, mut b) = (0.0, 0.0);
                for ky in 0..side as isize {
                    for kx in 0..side as isize {
                        let w = k[ky as usize * side + kx as usize];
                        a += w * x[at(j - (ky - h)) * s + at(i - (kx - h))];
                        b += w * x[at(j + (ky - h)) * s + at(i + (kx - h))];
                    }
                }
                let n = j as usize * s + i as usize;
                worst = worst.max((fwd[n] - a).abs()).max((adj[n] - b).abs());
                scale = scale.max(a.abs()).max(b.abs());
            }
        }
        assert!(
            worst < 1e-5 * scale,
            "{s} x {s}: worst {worst:e} of {scale:e}"
        );
        // It is f32: not the f64 answer to the last digits.
        assert!(worst > 1e-12 * scale, "{s} x {s}: {worst:e} looks like f64");
    }
}

/// The Wiener filter in f32 and f64 agree to f32 rounding on a noisy capture, and say which
/// precision they run in.
#[test]
fn wiener_in_single_precision_matches_double_to_its_rounding() {
    use metafab::restore::wiener::Precision;
    let s = 128;
    let k = gaussian(9, 1.5);
    let y: Vec<f64> = (0..s * s)
        .map(|i| 0.5 + 0.3 * ((i % s) as f64 * 0.21).sin() * ((i / s) as f64 * 0.13).cos())
        .collect();
    let psd = |fx: f64, fy: f64| 1e-3 / (fx * fx + fy * fy + 1e-4);
    let w64 = Wiener::new(&k, 9, s).unwrap();
    let w32 = Wiener::with_precision(&k, 9, s, Precision::F32).unwrap();
    assert_eq!(
        (w64.precision(), w32.precision()),
        (Precision::F64, Precision::F32)
    );
    let (a, b) = (
        w64.apply(&y, 1e-4, &psd).unwrap(),
        w32.apply(&y, 1e-4, &psd).unwrap(),
    );
    let worst = a
        .iter()
        .zip(&b)
        .map(|(p, q)| (p - q).abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-5, "f32 vs f64 Wiener: {worst:e}");
    let hs = w64
        .spectrum()
        .iter()
        .zip(w32.spectrum())
        .map(|(p, q)| (p - q).norm())
        .fold(0.0, f64::max);
    assert!(hs < 1e-6, "kernel spectra differ by {hs:e}");
}

#[test]
fn bad_sizes_are_one_line_errors() {
    assert!(Wiener::new(&[1.0; 4], 2, 8).is_err());
    let w = Wiener::new(&gaussian(3, 1.0), 3, 8).unwrap();
    let e = w
        .apply(&[0.0; 10], 1.0, &|_, _| 1.0)
        .unwrap_err()
        .to_string();
    assert!(!e.contains('\n') && e.contains("8 x 8"), "{e}");
    assert!(w.apply(&[0.0; 64], f64::NAN, &|_, _| 1.0).is_err());
}

/// A positive scene (bars on a floor), its blur by `k` and Gaussian noise of variance `s2`
/// (clipped at 0), from `seed`.
fn noisy_bars(k: &[f64], side: usize, s2: f64, seed: u64) -> (Vec<f64>, Vec<f64>) {
    let scene: Vec<f64> = (0..S * S)
        .map(|i| if (i % S / 4) % 2 == 0 { 1.0 } else { 0.2 })
        .collect();
    let mut y = convolve(&scene, k, side);
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let unit = Normal::new(0.0, 1.0).unwrap();
    for v in &mut y {
        *v = (*v + s2.sqrt() * unit.sample(&mut rng)).max(0.0);
    }
    (scene, y)
}

#[test]
fn richardson_lucy_keeps_the_flux_and_never_lowers_the_likelihood() {
    use metafab::restore::rl::{richardson_lucy, Blur, Convolution, RlOptions};
    let k = gaussian(9, 1.5);
    let blur = Convolution::new(&k, 9, S).unwrap();
    let (_, y) = noisy_bars(&k, 9, 1e-4, 3);
    let flux: f64 = y.iter().sum();
    let mut last = f64::NEG_INFINITY;
    for it in [1usize, 2, 5, 10, 20, 40] {
        let (x, rep) = richardson_lucy(
            &y,
            &blur,
            &RlOptions {
                max_iterations: it,
                noise_var: None,
                tv: None,
                offset: 0.0,
                accelerate: false,
                stall: 0.0,
                start: None,
                damping: None,
            },
        )
        .unwrap();
        assert_eq!(rep.iterations, it);
        let sum: f64 = x.iter().sum();
        assert!((sum / flux - 1.0).abs() < 1e-10, "flux {sum} vs {flux}");
        assert!(x.iter().all(|&v| v >= 0.0));
        // Poisson log-likelihood of y under H x.
        let hx = blur.forward(&x);
        let l: f64 = y
            .iter()
            .zip(&hx)
            .map(|(&a, &b)| if a > 0.0 { a * b.ln() - b } else { -b })
            .sum();
        assert!(
            l >= last - 1e-9 * l.abs(),
            "likelihood fell: {l} after {last}"
        );
        last = l;
    }
}

#[test]
fn richardson_lucy_stops_at_the_noise_level_without_the_ground_truth() {
    use metafab::restore::rl::{richardson_lucy, Convolution, RlOptions};
    let k = gaussian(9, 1.5);
    let blur = Convolution::new(&k, 9, S).unwrap();
    let s2 = 4e-4;
    let (scene, y) = noisy_bars(&k, 9, s2, 5);
    let (x, rep) = richardson_lucy(
        &y,
        &blur,
        &RlOptions {
            max_iterations: 500,
            noise_var: Some(vec![s2; S * S]),
            tv: None,
            offset: 0.0,
            accelerate: true,
            stall: 0.0,
            start: None,
            damping: None,
        },
    )
    .unwrap();
    assert!(rep.by_discrepancy && rep.iterations < 500, "{rep:?}");
    // The stop meets the noise exactly between two iterates (to rounding).
    assert!(rep.discrepancy <= 1.0 + 1e-9, "{rep:?}");
    let err = |a: &[f64]| {
        a.iter()
            .zip(&scene)
            .map(|(u, v)| (u - v) * (u - v))
            .sum::<f64>()
    };
    eprintln!(
        "RL stopped after {} iterations: error {:.3e} against the capture's {:.3e}",
        rep.iterations,
        err(&x),
        err(&y)
    );
    assert!(
        err(&x) < 0.7 * err(&y),
        "RL {} vs capture {}",
        err(&x),
        err(&y)
    );
}

/// The noise model against the sensor's own draws: flat fields at several levels through
/// `render::sensor::expose` (seeded), their sample variance in DN against the model.
#[test]
fn the_noise_model_matches_the_sensors_draws() {
    use metafab::render::sensor::{expose, SensorOptions};
    use metafab::restore::noise::NoiseModel;
    for bits in [8u32, 16] {
        let o = SensorOptions {
            bits,
            seed: 11,
            ..Default::default()
        };
        let model = NoiseModel::new(o.full_well_e, o.read_noise_e, o.bits, o.noise);
        let n = 128 * 128;
        // The brightest plane sets the exposure (0.9 of full well); the others are fractions.
        let levels = [1.0, 0.5, 0.1];
        let planes = [vec![levels[0]; n], vec![levels[1]; n], vec![levels[2]; n]];
        let (dn, _) = expose(&planes, &o);
        for (c, plane) in dn.iter().enumerate() {
            let v: Vec<f64> = plane.iter().map(|&d| d as f64).collect();
            let mean = v.iter().sum::<f64>() / n as f64;
            let var = v.iter().map(|d| (d - mean) * (d - mean)).sum::<f64>() / (n - 1) as f64;
            let want = model.variance_dn(mean);
            eprintln!(
                "{bits} bit, level {}: mean {mean:.1} DN, variance {var:.4} vs model {want:.4}",
                levels[c]
            );
            // 16384 samples: the sample variance is within 3 % (its relative standard error
            // is sqrt(2 / n) = 1.1 %).
            assert!((var / want - 1.0).abs() < 0.035, "{var} vs {want}");
        }
    }
}

#[test]
fn whites_damping_is_plain_rl_at_a_vanishing_threshold_and_freezes_at_a_huge_one() {
    use metafab::restore::rl::{richardson_lucy, Convolution, RlOptions};
    let k = gaussian(9, 1.5);
    let blur = Convolution::new(&k, 9, S).unwrap();
    let s2 = 4e-4;
    let (_, y) = noisy_bars(&k, 9, s2, 11);
    let run = |damping: Option<f64>| {
        richardson_lucy(
            &y,
            &blur,
            &RlOptions {
                max_iterations: 8,
                noise_var: Some(vec![s2; S * S]),
                tv: None,
                offset: 0.0,
                accelerate: false,
                stall: 0.0,
                start: None,
                damping,
            },
        )
        .unwrap()
    };
    let (plain, rp) = run(None);
    // T -> 0: every residual is beyond T sigma, the factor is 1, the ratio a / b.
    let (tiny, rt) = run(Some(1e-9));
    assert_eq!(rp.iterations, rt.iterations);
    let worst = plain
        .iter()
        .zip(&tiny)
        .map(|(a, b)| (a - b).abs() / a.abs().max(1e-12))
        .fold(0.0, f64::max);
    assert!(worst < 1e-12, "damped at T -> 0 vs plain: {worst}");
    // T huge: every residual is within it, U ~ 0, the ratio 1: the flat start stays.
    let (frozen, _) = run(Some(1e9));
    let flat = y.iter().sum::<f64>() / (S * S) as f64;
    let off = frozen
        .iter()
        .map(|v| (v - flat).abs() / flat)
        .fold(0.0, f64::max);
    assert!(off < 1e-6, "damped at T = 1e9 moved by {off}");
    // In between it damps the flat bars' noise: the damped estimate is smoother.
    let (mid, _) = run(Some(2.0));
    let tv = |x: &[f64]| (1..x.len()).map(|i| (x[i] - x[i - 1]).abs()).sum::<f64>();
    assert!(
        tv(&mid) < tv(&plain),
        "T = 2: {} vs plain {}",
        tv(&mid),
        tv(&plain)
    );
}
