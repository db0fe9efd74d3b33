//! The restorers' forward model and the restorers end to end on a synthetic PSF bank (two
//! wavelengths with Gaussian PSFs and lateral colour): the model reproduces the renderer's
//! capture of a grey scene, and jointly over the channels of a coloured one (where the
//! per-channel white-spectrum kernels miss it), with the joint blur's adjoint its transpose;
//! every restorer raises PSNR and SSIM over the flat-fielded capture;
//! TV-RL with lambda 0 is plain RL; the TV term vanishes on flat images and ramps;
//! compare-quality passes a file against itself and fails a regressed figure with exit 3; a
//! capture of the wrong size, bit depth, shape, a NaN pixel, or another bank is refused in one
//! line.

use metafab::progress::Progress;
use metafab::render::bank::{Bank, BankPsf, Landing};
use metafab::render::field::HeightCurve;
use metafab::render::model::{self, ModelOptions};
use metafab::render::scene::{Extent, Scene};
use metafab::render::{render, RenderOptions};
use metafab::restore::lowrank::{ChannelBlur, JointBlur, LowRank};
use metafab::restore::methods::{flat_fielded, restore, Method, RestoreOptions};
use metafab::restore::predict::{dn_per_power, noise_of};
use metafab::restore::quality::Layout;
use metafab::restore::rl::{richardson_lucy, tv_divergence, Blur, Convolution, RlOptions, Tv};

/// f-theta focal length at 532 nm (um/rad); 635 nm lands at `0.92` of it (lateral colour).
const F: f64 = 600.0;

fn gaussian(deg: f64, wl: f64, scale: f64, sigma_um: f64, power: f64) -> BankPsf {
    let (m, p) = (81usize, 0.25);
    let chief = scale * F * deg.to_radians();
    let centre = (chief / p).round() * p;
    let k = (m / 2) as f64;
    let norm = power / (std::f64::consts::TAU * sigma_um * sigma_um);
    let intensity = (0..m * m)
        .map(|i| {
            let (x, y) = (
                centre + ((i % m) as f64 - k) * p - chief,
                ((i / m) as f64 - k) * p,
            );
            norm * (-0.5 * (x * x + y * y) / (sigma_um * sigma_um)).exp()
        })
        .collect();
    BankPsf {
        field_deg: deg,
        wavelength_nm: wl,
        m,
        pitch_um: p,
        centre_um: centre,
        chief_um: chief,
        intensity,
        aperture_power: 1.0,
        zero_order: 0.0,
        stray: Landing {
            bin_um: 50.0,
            x0_um: -1000.0,
            y0_um: -500.0,
            nx: 40,
            ny: 20,
            power: vec![0.0; 800],
        },
    }
}

pub(crate) fn bank() -> Bank {
    let fields = [0.0, 10.0, 20.0, 30.0];
    let row = |wl: f64, scale: f64, s0: f64| -> Vec<BankPsf> {
        fields
            .iter()
            .map(|&d| gaussian(d, wl, scale, s0 + 0.04 * d, 1.0 - 0.01 * d))
            .collect()
    };
    Bank {
        dir: "synthetic".into(),
        fields_deg: fields.to_vec(),
        wavelengths_nm: vec![532.0, 635.0],
        psfs: vec![row(532.0, 1.0, 1.6), row(635.0, 0.92, 2.6)],
        object_distance_mm: None,
    }
}

fn scene(name: &str) -> Scene {
    Scene::builtin(
        name,
        128,
        Extent::Angular {
            full_width_deg: 36.0,
        },
    )
    .unwrap()
}

fn opts(noise: bool) -> RenderOptions {
    let mut o = RenderOptions::default();
    o.sensor.noise = noise;
    o.sensor.bits = 16;
    o.stray = false;
    o
}

fn rel_l2(a: &[f64], b: &[f64]) -> f64 {
    let num: f64 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum();
    let den: f64 = b.iter().map(|y| y * y).sum();
    (num / den).sqrt()
}

#[test]
fn the_joint_model_reproduces_the_render_of_a_coloured_scene() {
    let b = bank();
    let s = scene("colour-bars");
    let o = opts(false);
    let cap = render(&b, &s, &o, &Progress::hidden()).unwrap();
    let n = cap.pixels;
    let m = model::build(
        &b,
        n,
        o.pixel_um,
        s.theta_max(),
        dn_per_power(cap.report.electrons_per_unit_power, &o.sensor),
        &ModelOptions {
            keep_share: 0.01,
            ..ModelOptions::default()
        },
    )
    .unwrap();
    let ideal = m.ideal(&b, &s, &o.spectra);
    let joint = JointBlur::new(&m, 60, 1e-6);
    let u = joint.from_ideal(&ideal);
    // The primaries map back to the ideal image.
    let back = joint.ideal(&u);
    for c in 0..3 {
        let e = rel_l2(&back[c], &ideal[c]);
        assert!(e < 1e-9, "channel {c}: ideal -> primaries -> ideal {e}");
    }
    let hu = joint.forward(&u);
    let nn = n * n;
    for c in 0..3 {
        let y: Vec<f64> = cap.dn[c].iter().map(|&v| v as f64).collect();
        if y.iter().all(|v| *v == 0.0) {
            continue;
        }
        let ej = rel_l2(&hu[c * nn..(c + 1) * nn], &y);
        let z: Vec<f64> = ideal[c]
            .iter()
            .zip(&m.flat[c])
            .map(|(a, f)| a * f)
            .collect();
        let ec = rel_l2(&ChannelBlur::new(&m, c, 60, 1e-6).forward(&z), &y);
        eprintln!("channel {c}: joint model vs render {ej:.4}, per-channel white kernel {ec:.4}");
        // Measured 0.0055 (R), 0.0002 (G, B) joint; 0.0895, 0.0041, 0.0002 with the white
        // kernels. The joint model is exact but for the warp's bilinear smoothing (as by wavelength on
        // the grey scene); the white kernel gives each colour bar white's 532 / 635 nm mix.
        assert!(ej < 0.015, "channel {c}: joint model vs render {ej}");
        if c == 0 {
            assert!(ec > 2.0 * ej, "R: white kernel {ec} vs joint {ej}");
        }
    }
    // <H u, v> = <u, H^T v> on seeded vectors.
    let mut seed = 7u64;
    let mut draw = |k: usize| -> Vec<f64> {
        (0..k)
            .map(|_| {
                seed = seed
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (seed >> 11) as f64 / (1u64 << 53) as f64
            })
            .collect()
    };
    let (a, v) = (draw(3 * nn), draw(3 * nn));
    let lhs: f64 = joint.forward(&a).iter().zip(&v).map(|(x, y)| x * y).sum();
    let rhs: f64 = a.iter().zip(joint.adjoint(&v)).map(|(x, y)| x * y).sum();
    assert!(
        (lhs - rhs).abs() < 1e-10 * lhs.abs(),
        "adjoint: {lhs} vs {rhs}"
    );
}

#[test]
fn the_model_reproduces_the_render_of_a_grey_scene() {
    let b = bank();
    let s = scene("bars");
    let o = opts(false);
    let cap = render(&b, &s, &o, &Progress::hidden()).unwrap();
    let n = cap.pixels;
    let m = model::build(
        &b,
        n,
        o.pixel_um,
        s.theta_max(),
        dn_per_power(cap.report.electrons_per_unit_power, &o.sensor),
        // Every wavelength with 1 % of a channel (the default, 3 %, leaves G's 635 nm share
        // out, and the model then misses G's capture by that share: 0.9 %).
        &ModelOptions {
            keep_share: 0.01,
            ..ModelOptions::default()
        },
    )
    .unwrap();
    // R keeps both wavelengths.
    assert_eq!(m.kept[0].len(), 2, "{:?}", m.kept);
    let ideal = m.ideal(&b, &s, &o.spectra);
    for (c, t) in ideal.iter().enumerate() {
        let z: Vec<f64> = t.iter().zip(&m.flat[c]).map(|(a, f)| a * f).collect();
        let hz = LowRank::new(&m, c, 60, 1e-6).forward(&z);
        let hs = ChannelBlur::new(&m, c, 60, 1e-6).forward(&z);
        let y: Vec<f64> = cap.dn[c].iter().map(|&v| v as f64).collect();
        let e = rel_l2(&hz, &y);
        let es = rel_l2(&hs, &y);
        eprintln!("channel {c}: model vs render {e:.4}, by wavelength {es:.4}");
        // Measured 0.0097 (R: the warp's bilinear interpolation of the 635 nm part smooths
        // sharp bars by up to half a pixel), 0.0008 (G), 0.0003 (B).
        assert!(
            es < if c == 0 { 0.015 } else { 0.002 },
            "channel {c}: the model by wavelength vs render {es}"
        );
        // Measured 0.0367 (R), 0.0008 (G), 0.0003 (B). R's 635 nm image is displaced by its lateral
        // colour (8 % of the height), and the displacement turns with the azimuth between the
        // model's nodes 30 deg apart: the model's stated approximation, largest where the
        // displacement is.
        let tol = if c == 0 { 0.05 } else { 0.005 };
        assert!(e < tol, "channel {c}: model vs render {e}");
    }
}

#[test]
fn every_restorer_raises_psnr_and_ssim_over_the_capture() {
    let b = bank();
    for name in ["bars", "star"] {
        let s = scene(name);
        let o = opts(true);
        let cap = render(&b, &s, &o, &Progress::hidden()).unwrap();
        let n = cap.pixels;
        let m = model::build(
            &b,
            n,
            o.pixel_um,
            s.theta_max(),
            dn_per_power(cap.report.electrons_per_unit_power, &o.sensor),
            &ModelOptions::default(),
        )
        .unwrap();
        let ideal = m.ideal(&b, &s, &o.spectra);
        let curve = HeightCurve::new(&b.psfs[0]).unwrap();
        let layout = Layout::new(&s, &curve, &m);
        let y: [Vec<f64>; 3] = cap
            .dn
            .clone()
            .map(|c| c.iter().map(|&v| v as f64).collect());
        let before = layout.measure(&flat_fielded(&m, &y), &ideal, n).unwrap();
        for method in Method::ALL {
            let r = restore(
                &b,
                &m,
                &o.spectra,
                &noise_of(&o.sensor),
                &y,
                &RestoreOptions {
                    method,
                    ..Default::default()
                },
            )
            .unwrap();
            let q = layout.measure(&r.ideal, &ideal, n).unwrap();
            assert!(
                q.psnr_db > before.psnr_db && q.ssim > before.ssim,
                "{name} {method:?}: PSNR {} vs {}, SSIM {} vs {}; {:?}",
                q.psnr_db,
                before.psnr_db,
                q.ssim,
                before.ssim,
                r.channels
            );
        }
    }
}

#[test]
fn tv_rl_with_lambda_zero_is_plain_rl_and_tv_vanishes_on_ramps() {
    let s = 32;
    let k: Vec<f64> = (0..25)
        .map(|i| {
            let (x, y) = ((i % 5) as f64 - 2.0, (i / 5) as f64 - 2.0);
            (-(x * x + y * y) / 2.0).exp()
        })
        .collect();
    let t: f64 = k.iter().sum();
    let k: Vec<f64> = k.iter().map(|v| v / t).collect();
    let blur = Convolution::new(&k, 5, s).unwrap();
    let x: Vec<f64> = (0..s * s).map(|i| 1.0 + ((i * 7) % 11) as f64).collect();
    let y = blur.forward(&x);
    let go = |tv| {
        richardson_lucy(
            &y,
            &blur,
            &RlOptions {
                tv,
                max_iterations: 15,
                offset: 0.0,
                accelerate: true,
                stall: 0.0,
                start: None,
                damping: None,
                noise_var: None,
            },
        )
        .unwrap()
        .0
    };
    assert_eq!(
        go(None),
        go(Some(Tv {
            lambda: 0.0,
            width: s,
        }))
    );
    // A positive lambda changes the result but keeps it non-negative and finite.
    let tv = go(Some(Tv {
        lambda: 0.01,
        width: s,
    }));
    assert!(tv.iter().all(|v| v.is_finite() && *v >= 0.0));
    assert!(rel_l2(&tv, &go(None)) > 1e-6);
    // div(grad x / |grad x|) is 0 on a constant image, and on a ramp away from its borders.
    assert!(tv_divergence(&vec![3.0; s * s], s)
        .iter()
        .all(|v| *v == 0.0));
    let ramp: Vec<f64> = (0..s * s).map(|i| 1.0 + (i % s) as f64 * 0.5).collect();
    let d = tv_divergence(&ramp, s);
    for j in 1..s - 1 {
        for i in 1..s - 1 {
            assert!(d[j * s + i].abs() < 1e-12, "({i}, {j}): {}", d[j * s + i]);
        }
    }
}

#[test]
fn the_shifted_poisson_offset_keeps_rl_bounded_where_the_model_is_dark() {
    // A capture with read noise where the model predicts nothing: the plain ratio y / H x
    // explodes there, the shifted one does not.
    let s = 32;
    let mut k = vec![0.0; 9];
    k[4] = 1.0;
    let blur = Convolution::new(&k, 3, s).unwrap();
    let mut y = vec![0.0; s * s];
    for (i, v) in y.iter_mut().enumerate() {
        if i % s < s / 2 {
            *v = 100.0;
        } else if i % 7 == 0 {
            *v = 1.0; // a read-noise count in the dark half
        }
    }
    let run = |offset| {
        richardson_lucy(
            &y,
            &blur,
            &RlOptions {
                tv: None,
                max_iterations: 30,
                offset,
                accelerate: true,
                stall: 0.0,
                start: None,
                damping: None,
                noise_var: None,
            },
        )
        .unwrap()
        .0
    };
    let shifted = run(3.4);
    // The identity blur: shifted RL converges toward y (+ its offset's pull), never above 2x.
    assert!(shifted.iter().zip(&y).all(|(a, b)| *a <= 2.0 * b + 1.0));
}

/// A quality.json with one scene and one method.
fn quality_json(psnr: f64, delta_e: f64) -> String {
    let q = |p: f64| {
        serde_json::json!({
            "psnr_db": p, "ssim": 0.9, "ssim_channels": [0.9, 0.9, 0.9],
            "contrast_centre": [0.8, 0.9, 0.7], "contrast_edge": null,
            "mtf50_edge_cycles_per_mm": null, "mtf50_star_cycles_per_mm": null,
            "mtf_edge_half_nyquist": null, "delta_e00": delta_e
        })
    };
    serde_json::json!({
        "bank": "backsim", "bank_mtf_sha256": "x", "reference_nm": 532.0, "seconds": 1.0,
        "scenes": [{
            "scene": "builtin:bars", "extent_deg": 99.0, "pixels": 10, "restored_pixels": 10,
            "crop_pixels": 8, "render_seconds": 1.0, "model_seconds": 1.0,
            "capture": q(14.0),
            "methods": [{"method": "rl", "quality": q(psnr), "seconds": 1.0}]
        }]
    })
    .to_string()
}

#[test]
fn compare_quality_passes_itself_and_fails_a_regressed_figure_with_exit_3() {
    let d = crate::util::tempdir();
    let base = crate::util::write(d.path(), "base.json", &quality_json(26.0, 5.0));
    let same = crate::util::write(d.path(), "same.json", &quality_json(26.0, 5.0));
    let within = crate::util::write(d.path(), "within.json", &quality_json(25.9, 5.05));
    let worse = crate::util::write(d.path(), "worse.json", &quality_json(24.0, 5.0));
    let colour = crate::util::write(d.path(), "colour.json", &quality_json(26.0, 6.0));
    let run = |new: &std::path::Path| {
        crate::util::metafab(
            d.path(),
            &[
                "compare-quality",
                base.to_str().unwrap(),
                new.to_str().unwrap(),
                "--out",
                d.path().join("cmp").to_str().unwrap(),
            ],
        )
    };
    for ok in [&same, &within] {
        let o = run(ok);
        assert_eq!(
            o.status.code(),
            Some(0),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    for bad in [&worse, &colour] {
        let o = run(bad);
        assert_eq!(
            o.status.code(),
            Some(3),
            "{}",
            String::from_utf8_lossy(&o.stdout)
        );
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        assert!(String::from_utf8_lossy(&o.stdout).contains("REGRESSED builtin:bars rl"));
    }
    // A broken file is a one-line input error (exit 2).
    let broken = crate::util::write(d.path(), "broken.json", "{\"scenes\": 3}");
    let o = run(&broken);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("allowed"));
}

#[test]
fn a_wrong_capture_is_a_one_line_error() {
    use metafab::restore::capture::{check_bank, load};
    let d = crate::util::tempdir();
    let n = 6usize;
    let record = |bits: u32, sha: &str| {
        serde_json::json!({
            "scene": "builtin:bars", "pixels": n, "pixel_um": 2.0, "scene_max_field_deg": 20.0,
            "electrons_per_unit_power": 1.0, "bank": "backsim", "bank_mtf_sha256": sha,
            "sensor": {"full_well_e": 10000.0, "read_noise_e": 2.5, "bits": bits, "noise": true}
        })
        .to_string()
    };
    let png = |w: u32, h: u32, sixteen: bool| -> Vec<u8> {
        let mut out = Vec::new();
        if sixteen {
            image::ImageBuffer::<image::Rgb<u16>, _>::from_raw(
                w,
                h,
                vec![7u16; (w * h * 3) as usize],
            )
            .unwrap()
            .write_to(&mut std::io::Cursor::new(&mut out), image::ImageFormat::Png)
            .unwrap();
        } else {
            image::ImageBuffer::<image::Rgb<u8>, _>::from_raw(
                w,
                h,
                vec![7u8; (w * h * 3) as usize],
            )
            .unwrap()
            .write_to(&mut std::io::Cursor::new(&mut out), image::ImageFormat::Png)
            .unwrap();
        }
        out
    };
    let case = |name: &str, json: Option<String>, file: &str, bytes: Vec<u8>| {
        let dir = d.path().join(name);
        std::fs::create_dir_all(&dir).unwrap();
        if let Some(j) = json {
            std::fs::write(dir.join("render.json"), j).unwrap();
        }
        let p = dir.join(file);
        std::fs::write(&p, bytes).unwrap();
        p
    };
    // A good one loads, at its DN.
    let good = case(
        "good",
        Some(record(8, "s")),
        "capture.png",
        png(6, 6, false),
    );
    let c = load(&good).unwrap();
    assert!(c
        .dn
        .iter()
        .all(|ch| ch.len() == n * n && ch.iter().all(|&v| v == 7.0)));
    let expect = |p: &std::path::Path, words: &[&str]| {
        let e = load(p)
            .err()
            .unwrap_or_else(|| panic!("{} loaded", p.display()))
            .to_string();
        assert_eq!(e.lines().count(), 1, "{e}");
        for w in words {
            assert!(e.contains(w), "{e} lacks {w}");
        }
    };
    expect(
        &case("nojson", None, "capture.png", png(6, 6, false)),
        &["render.json", "allowed"],
    );
    expect(
        &case(
            "size",
            Some(record(8, "s")),
            "capture.png",
            png(5, 6, false),
        ),
        &["5 x 6", "allowed"],
    );
    expect(
        &case(
            "bits",
            Some(record(16, "s")),
            "capture.png",
            png(6, 6, false),
        ),
        &["bit depth", "allowed"],
    );
    expect(
        &case("ext", Some(record(8, "s")), "capture.tif", png(6, 6, false)),
        &["extension", "allowed"],
    );
    let mut data = vec![1.0; n * n * 3];
    data[7] = f64::NAN;
    let npy = metafab::npy::npy_bytes(&[n, n, 3], &data);
    expect(
        &case("nan", Some(record(8, "s")), "capture.npy", npy),
        &["row 0, column 2, channel 1", "finite"],
    );
    let npy = metafab::npy::npy_bytes(&[n, n], &vec![1.0; n * n]);
    expect(
        &case("shape", Some(record(8, "s")), "capture.npy", npy),
        &["shape", "allowed"],
    );
    // Another bank: the sha256 of its mtf.json differs.
    let bank = d.path().join("bank");
    std::fs::create_dir_all(&bank).unwrap();
    std::fs::write(bank.join("mtf.json"), "{}").unwrap();
    let e = check_bank(&c, &bank).unwrap_err().to_string();
    assert!(
        e.contains("another recipe") && e.lines().count() == 1,
        "{e}"
    );
}

#[test]
fn registration_undoes_lateral_colour_on_a_smooth_field() {
    use metafab::restore::register::register;
    let b = bank();
    let s = scene("bars");
    let o = opts(false);
    let n = 128;
    let m = model::build(
        &b,
        n,
        o.pixel_um,
        s.theta_max(),
        1.0,
        &ModelOptions {
            keep_share: 0.01,
            ..ModelOptions::default()
        },
    )
    .unwrap();
    assert_eq!(m.spectral.len(), 2);
    // Each wavelength's image of a smooth field (different per wavelength), carried by its
    // warp W_l, mixed by the channels' responses: y_c = sum_l R_cl W_l g_l.
    let g = |l: usize| -> Vec<f64> {
        (0..n * n)
            .map(|p| {
                let (x, y) = ((p % n) as f64, (p / n) as f64);
                1.0 + 0.5
                    * (std::f64::consts::TAU * x / (40.0 + 10.0 * l as f64)).sin()
                    * (std::f64::consts::TAU * y / 30.0).cos()
            })
            .collect()
    };
    let mut y = vec![vec![0.0; n * n]; 3];
    let mut want = vec![vec![0.0; n * n]; 3];
    for (l, sp) in m.spectral.iter().enumerate() {
        let gl = g(l);
        let wl = sp.warp(&gl, n);
        for c in 0..3 {
            for p in 0..n * n {
                y[c][p] += sp.resp[c] * wl[p];
                want[c][p] += sp.resp[c] * gl[p];
            }
        }
    }
    let r = register(&m, &y);
    assert!(r.exact, "two wavelengths, three channels: {r:?}");
    // Inside the image circle, away from its rim (where the warp has no source).
    let inside: Vec<usize> = (0..n * n)
        .filter(|&p| {
            let (x, yy) = ((p % n) as f64 - 63.5, (p / n) as f64 - 63.5);
            x.hypot(yy) < 50.0 && m.theta[p].is_finite()
        })
        .collect();
    let err = |a: &[f64], c: usize| {
        let num: f64 = inside.iter().map(|&p| (a[p] - want[c][p]).powi(2)).sum();
        let den: f64 = inside.iter().map(|&p| want[c][p].powi(2)).sum();
        (num / den).sqrt()
    };
    for c in 0..3 {
        if want[c].iter().all(|v| *v == 0.0) {
            continue;
        }
        let (before, after) = (err(&y[c], c), err(&r.y[c], c));
        eprintln!("channel {c}: unregistered {before:.4}, registered {after:.5}");
        // Left: bilinear resampling, twice, of a field with a 30 px period.
        assert!(after < 5e-3, "channel {c}: registered {after}");
        if before > 0.01 {
            assert!(after < 0.1 * before, "channel {c}: {after} vs {before}");
        }
    }
}
