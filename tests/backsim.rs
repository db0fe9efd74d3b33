//! Back-simulation against exact answers: the band-limited / shifted angular spectrum against a
//! direct Rayleigh–Sommerfeld sum, power conservation, a case where plain ASM aliases (and is
//! refused), the chirp-z zoom against a direct DFT, and an ideal lens against the Airy pattern
//! and the diffraction-limited MTF.

use metafab::backsim::propagate::czt::ZoomPlan2;
use metafab::backsim::propagate::rs_direct::rs_field;
use metafab::backsim::propagate::{AsmPlan, AsmSpec, BandLimit, Grid, Layer, Method};
use num_complex::Complex64;
use rustfft::FftPlanner;
use std::f64::consts::{PI, TAU};

const WL: f64 = 0.5;

/// A disc of `radius` with a raised-cosine edge 3 um wide (so that its angular spectrum is
/// compact and a band limit can be exact to 1e-3), tilted to direction cosine `sx`.
fn disc(grid: &Grid, radius: f64, sx: f64) -> Vec<Complex64> {
    let n = grid.n;
    let w = 3.0;
    let mut u = vec![Complex64::new(0.0, 0.0); n * n];
    for j in 0..n {
        for i in 0..n {
            let (x, y) = (grid.x(i), grid.y(j));
            let r = x.hypot(y);
            let amp = if r <= radius - w {
                1.0
            } else if r < radius {
                0.5 * (1.0 + (std::f64::consts::PI * (r - (radius - w)) / w).cos())
            } else {
                0.0
            };
            if amp > 0.0 {
                u[j * n + i] = Complex64::from_polar(amp, std::f64::consts::TAU * sx * x / WL);
            }
        }
    }
    u
}

fn sample(field: &[Complex64], grid: &Grid, x: f64, y: f64) -> Complex64 {
    let i = ((x - grid.cx_um) / grid.pitch_um).round() as i64 + (grid.n / 2) as i64;
    let j = ((y - grid.cy_um) / grid.pitch_um).round() as i64 + (grid.n / 2) as i64;
    field[j as usize * grid.n + i as usize]
}

/// Max |a - b| / max |b| over points.
fn rel_err(a: &[Complex64], b: &[Complex64]) -> f64 {
    let m = b.iter().map(|v| v.norm()).fold(0.0, f64::max);
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).norm())
        .fold(0.0, f64::max)
        / m
}

fn region(cx: f64, half: f64, pitch: f64) -> Vec<(f64, f64)> {
    let k = (half / pitch).round() as i64;
    let mut pts = Vec::new();
    for j in (-k..=k).step_by(4) {
        for i in (-k..=k).step_by(4) {
            pts.push((cx + i as f64 * pitch, j as f64 * pitch));
        }
    }
    pts
}

fn plan(grid: Grid, z: f64, method: Method) -> AsmPlan {
    AsmPlan::new(
        AsmSpec {
            grid,
            wavelength_um: WL,
            layers: vec![Layer {
                thickness_um: z,
                index: 1.0,
            }],
            method,
            alias_tolerance: 1e-6,
            cell_um: None,
        },
        &mut FftPlanner::new(),
    )
    .expect("plan")
}

fn grid(n: usize, cx: f64) -> Grid {
    Grid {
        n,
        pitch_um: 0.25,
        cx_um: cx,
        cy_um: 0.0,
    }
}

#[test]
fn band_limited_asm_matches_rayleigh_sommerfeld() {
    let g = grid(256, 0.0);
    let (a, b, z) = (8.0, 10.0, 30.0);
    let src = disc(&g, a, 0.0);
    let bl = BandLimit {
        offset_um: [0.0, 0.0],
        half_range_um: [g.width_um() - a - b; 2],
    };
    let p = plan(g, z, Method::BandLimited(bl));
    let mut u = src.clone();
    let mut tmp = vec![Complex64::new(0.0, 0.0); g.n * g.n];
    let acc = p.propagate(&mut u, &mut tmp).unwrap();
    let pts = region(0.0, b, g.pitch_um);
    let exact = rs_field(&src, &g, WL, 1.0, z, &pts);
    let asm: Vec<Complex64> = pts.iter().map(|&(x, y)| sample(&u, &g, x, y)).collect();
    let e = rel_err(&asm, &exact);
    eprintln!("BL-ASM vs RS: rel err {e:.2e}, {acc:?}");
    assert!(e < 1e-3, "relative field error {e}");
}

#[test]
fn power_is_conserved_up_to_the_stated_cuts() {
    let g = grid(128, 0.0);
    let src = disc(&g, 6.0, 0.3);
    for method in [
        Method::BandLimited(BandLimit::matsushima(&g, [0.0, 0.0])),
        Method::PlainUnchecked {
            offset_um: [0.0, 0.0],
        },
    ] {
        let p = plan(g, 40.0, method);
        let mut u = src.clone();
        let mut tmp = vec![Complex64::new(0.0, 0.0); g.n * g.n];
        let acc = p.propagate(&mut u, &mut tmp).unwrap();
        let p_in = metafab::backsim::propagate::power(&src, g.pitch_um);
        let p_out = metafab::backsim::propagate::power(&u, g.pitch_um);
        // Parseval: the input power is split exactly into kept, aliased and evanescent parts.
        let split = acc.power_kept + acc.power_aliased + acc.power_evanescent;
        assert!((split - p_in).abs() < 1e-12 * p_in, "{split} vs {p_in}");
        assert!((acc.power_in - p_in).abs() < 1e-12 * p_in);
        let expect = match method {
            Method::BandLimited(_) => acc.power_kept,
            _ => acc.power_kept + acc.power_aliased,
        };
        assert!(
            (p_out - expect).abs() < 1e-10 * p_in,
            "{method:?}: out {p_out} expected {expect}"
        );
        assert!(acc.power_evanescent < 1e-2 * p_in);
    }
}

#[test]
fn plain_asm_aliases_at_long_distance_and_wide_angle_and_is_refused() {
    // A 30 deg beam over 200 um walks 115 um: far out of a 64 um window.
    let (n, a, z, sx) = (256, 8.0, 200.0, 0.5);
    let g = grid(n, 0.0);
    let src = disc(&g, a, sx);
    let walk = z * sx / (1.0f64 - sx * sx).sqrt();
    let mut tmp = vec![Complex64::new(0.0, 0.0); n * n];
    // Checked plain ASM refuses, naming the reason.
    let p = plan(
        g,
        z,
        Method::Plain {
            offset_um: [0.0; 2],
        },
    );
    let err = p
        .propagate(&mut src.clone(), &mut tmp)
        .unwrap_err()
        .to_string();
    assert!(err.contains("alias"), "{err}");
    // Unchecked plain ASM puts the beam (wrapped by a whole window) where the truth is dark.
    let wrapped = walk - (walk / g.width_um()).round() * g.width_um();
    let pts = region(
        (wrapped / g.pitch_um).round() * g.pitch_um,
        10.0,
        g.pitch_um,
    );
    let truth = rs_field(&src, &g, WL, 1.0, z, &pts);
    let truth_max = truth.iter().map(|v| v.norm()).fold(0.0, f64::max);
    let mut u = src.clone();
    p_unchecked(&g, z).propagate(&mut u, &mut tmp).unwrap();
    let plain_max = pts
        .iter()
        .map(|&(x, y)| sample(&u, &g, x, y).norm())
        .fold(0.0, f64::max);
    eprintln!("aliasing case: truth max {truth_max:.3e}, plain ASM max {plain_max:.3e}");
    assert!(plain_max > 10.0 * truth_max, "plain ASM should alias here");
    // The shifted band-limited method follows the beam and matches the direct sum there
    // (on a 128 um window: the band a 64 um window keeps cuts 8e-4 of the power, 5e-3 error).
    let g = grid(2 * n, 0.0);
    let src = disc(&g, a, sx);
    let mut tmp = vec![Complex64::new(0.0, 0.0); 4 * n * n];
    let offset = (walk / g.pitch_um).round() * g.pitch_um;
    let b = 10.0;
    let bl = BandLimit {
        offset_um: [offset, 0.0],
        half_range_um: [g.width_um() - a - b; 2],
    };
    let p = plan(g, z, Method::BandLimited(bl));
    let mut u = src.clone();
    p.propagate(&mut u, &mut tmp).unwrap();
    let out = grid(2 * n, offset);
    let pts = region(offset, b, g.pitch_um);
    let exact = rs_field(&src, &g, WL, 1.0, z, &pts);
    let asm: Vec<Complex64> = pts.iter().map(|&(x, y)| sample(&u, &out, x, y)).collect();
    let e = rel_err(&asm, &exact);
    eprintln!("shifted BL-ASM vs RS at the walked-off beam: rel err {e:.2e}");
    assert!(e < 1e-3, "shifted: relative field error {e}");
}

fn p_unchecked(g: &Grid, z: f64) -> AsmPlan {
    plan(
        *g,
        z,
        Method::PlainUnchecked {
            offset_um: [0.0; 2],
        },
    )
}

#[test]
fn chirp_z_zoom_matches_a_direct_dft() {
    let n = 32;
    let w = 8.0;
    let mut spec = vec![Complex64::new(0.0, 0.0); n * n];
    for (k, s) in spec.iter_mut().enumerate() {
        *s = Complex64::new(((k * 7) % 13) as f64 - 6.0, ((k * 5) % 11) as f64 - 5.0);
    }
    let (m, delta, origin) = (9, 0.07, [-0.3, 0.45]);
    let z = ZoomPlan2::new(n, w, m, delta, origin, &mut FftPlanner::new());
    let got = z.run(&spec);
    let f = |k: usize| {
        let kk = if k < n / 2 {
            k as f64
        } else {
            k as f64 - n as f64
        };
        kk / w
    };
    let mut max_err: f64 = 0.0;
    for r in 0..m {
        for c in 0..m {
            let (x, y) = (origin[0] + c as f64 * delta, origin[1] + r as f64 * delta);
            let mut acc = Complex64::new(0.0, 0.0);
            for ky in 0..n {
                for kx in 0..n {
                    let ph = std::f64::consts::TAU * (f(kx) * x + f(ky) * y);
                    acc += spec[ky * n + kx] * Complex64::from_polar(1.0, ph);
                }
            }
            acc /= (n * n) as f64;
            max_err = max_err.max((acc - got[r * m + c]).norm());
        }
    }
    assert!(max_err < 1e-10, "{max_err}");
}

/// Bessel J1 by the trapezoid rule on (1/pi) int_0^pi cos(t - x sin t) dt (spectrally
/// accurate for a periodic integrand).
fn bessel_j1(x: f64) -> f64 {
    let k = 400;
    let h = std::f64::consts::PI / k as f64;
    let mut s = 0.0;
    for i in 0..=k {
        let t = i as f64 * h;
        let w = if i == 0 || i == k { 0.5 } else { 1.0 };
        s += w * (t - x * t.sin()).cos();
    }
    s * h / std::f64::consts::PI
}

#[test]
fn ideal_lens_images_the_airy_pattern_and_the_diffraction_limited_mtf() {
    use metafab::backsim::efficiency::spot_figures;
    use metafab::backsim::mtf::{diffraction_mtf, mtf_curve};
    use metafab::backsim::psf::Psf;
    let (a, f): (f64, f64) = (15.0, 100.0);
    let na = a / (a * a + f * f).sqrt();
    let g = grid(512, 0.0);
    let k = std::f64::consts::TAU / WL;
    let n = g.n;
    let mut u = vec![Complex64::new(0.0, 0.0); n * n];
    for j in 0..n {
        for i in 0..n {
            let (x, y) = (g.x(i), g.y(j));
            let r2 = x * x + y * y;
            if r2 <= a * a {
                u[j * n + i] = Complex64::from_polar(1.0, -k * ((r2 + f * f).sqrt() - f));
            }
        }
    }
    let p_in = metafab::backsim::propagate::power(&u, g.pitch_um);
    let b = 56.0;
    let bl = BandLimit {
        offset_um: [0.0, 0.0],
        half_range_um: [g.width_um() - a - b; 2],
    };
    let p = plan(g, f, Method::BandLimited(bl));
    let mut tmp = vec![Complex64::new(0.0, 0.0); n * n];
    p.propagate(&mut u, &mut tmp).unwrap();
    let mut psf = None;
    Psf::accumulate(&g, &u, b, 1.0, &mut psf);
    let psf = psf.unwrap();
    let fig = spot_figures(&psf);
    // Airy pattern I(r) / I(0) = (2 J1(v) / v)^2, v = 2 pi NA r / lambda, along x and y.
    let c = psf.m / 2;
    let mut airy_err: f64 = 0.0;
    for d in 1..40 {
        let r = d as f64 * g.pitch_um;
        let v = std::f64::consts::TAU * na * r / WL;
        let ideal = (2.0 * bessel_j1(v) / v).powi(2);
        for val in [
            psf.intensity[c * psf.m + c + d],
            psf.intensity[(c + d) * psf.m + c],
        ] {
            airy_err = airy_err.max((val / psf.intensity[c * psf.m + c] - ideal).abs());
        }
    }
    // Strehl against the same pupil and power: peak = P pi NA^2 / lambda^2.
    let strehl = fig.peak / (p_in * std::f64::consts::PI * na * na / (WL * WL));
    // MTF against the diffraction limit, both directions, 0 to the cut-off.
    let vc = 2.0 * na / WL * 1e3;
    let freqs: Vec<f64> = (0..=60).map(|i| vc * i as f64 / 60.0).collect();
    let mut mtf_err: f64 = 0.0;
    for tangential in [true, false] {
        for [v, m] in mtf_curve(&psf, tangential, &freqs) {
            mtf_err = mtf_err.max((m - diffraction_mtf(v, vc)).abs());
        }
    }
    let fwhm_ideal = 0.5145 * WL / na;
    eprintln!(
        "ideal lens NA {na:.4}: Airy max err {airy_err:.2e}, Strehl {strehl:.4}, MTF max err {mtf_err:.2e}, FWHM {:.4} vs {:.4} um, peak at ({:.3}, {:.3})",
        fig.fwhm_um, fwhm_ideal, fig.peak_x_um, fig.peak_y_um
    );
    assert!(airy_err < 0.01, "Airy pattern error {airy_err}");
    assert!(mtf_err < 0.01, "MTF error {mtf_err}");
    assert!((strehl - 1.0).abs() < 0.02, "Strehl {strehl}");
    assert!((fig.fwhm_um - fwhm_ideal).abs() < 0.05 * fwhm_ideal);
}

/// The default recipe reduced to two fields at one wavelength (fast).
pub(crate) fn quick_recipe(
    dir: &std::path::Path,
    fields: &str,
    wavelengths: &str,
) -> std::path::PathBuf {
    let text = std::fs::read_to_string(crate::util::default_recipe()).unwrap();
    let i = text.find("[backsim]").expect("[backsim] section");
    let text = format!(
        "{}[backsim]\nfields_deg = {fields}\nwavelengths_um = {wavelengths}\npolarisations = \"te\"\n",
        &text[..i]
    );
    crate::util::write(dir, "quick.toml", &text)
}

#[test]
fn backsim_cli_end_to_end_and_bad_input() {
    let dir = crate::util::tempdir();
    let d = dir.path();
    // The point-sample model: its 7-level quantisation physics is exact below; the cell
    // model is checked against it at the end.
    let recipe = quick_recipe(d, "[0.0, 70.0]", "[0.532]");
    let text = std::fs::read_to_string(&recipe).unwrap() + "cell_model = \"point\"\n";
    std::fs::write(&recipe, text).unwrap();
    let r = recipe.to_str().unwrap();
    let out = crate::util::metafab(d, &["design", r, "--out", "o", "--quiet"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = crate::util::metafab(
        d,
        &["backsim", r, "--out", "o", "--quiet", "--synthetic-library"],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(d.join("o/backsim/mtf.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let fields = v["fields"].as_array().unwrap();
    assert_eq!(fields.len(), 2);
    for f in fields {
        for key in [
            "angle_deg",
            "wavelength_nm",
            "strehl_excl_post_loss",
            "strehl_incl_post_loss",
            "efficiency",
            "fwhm_tangential_um",
            "fwhm_sagittal_um",
            "fwhm_geomean_um",
            "image_height_um",
            "miss_fraction",
            "mtf_tangential",
            "mtf_sagittal",
            "diffraction_limit",
        ] {
            assert!(!f[key].is_null(), "missing {key}");
        }
    }
    // Physics of the synthetic library (TE: T = 0.95 (1 - 0.35 sin^2 theta_sub), seven ideal
    // levels): the post loss is 1 - T at the field's substrate incidence (0 and 40 deg), the
    // Strehl near the 7-level scalar efficiency sinc^2(1/7) = 0.935 on axis, and at 70 deg
    // that times the design's own Strehl there (0.911 on 64 ideal levels since the design
    // holds NA 0.167: its 70 deg spot is 0.63 um RMS), 0.852 as measured; the efficiency and
    // FWHM as measured when these tests were written (regression anchors, +-0.01 and Airy
    // 0.5145 lambda / NA).
    let sinc2 = {
        let x = std::f64::consts::PI / 7.0;
        (x.sin() / x).powi(2)
    };
    for (f, (eff, strehl, strehl_tol)) in fields
        .iter()
        .zip([(0.830, sinc2, 0.015), (0.708, 0.852, 0.02)])
    {
        let inc = f["incidence_deg"].as_f64().unwrap().to_radians();
        let t = 0.95 * (1.0 - 0.35 * inc.sin().powi(2));
        let loss = f["power"]["post_loss"].as_f64().unwrap();
        assert!(
            (loss - (1.0 - t)).abs() < 0.005,
            "{}: post loss {loss} vs {}",
            f["angle_deg"],
            1.0 - t
        );
        let s = f["strehl_excl_post_loss"].as_f64().unwrap();
        assert!(
            (s - strehl).abs() < strehl_tol,
            "{}: Strehl {s} vs {strehl}",
            f["angle_deg"]
        );
        let e = f["efficiency"].as_f64().unwrap();
        assert!(
            (e - eff).abs() < 0.01,
            "{}: efficiency {e} vs {eff}",
            f["angle_deg"]
        );
        assert_eq!(f["power"]["focal_disc"].as_f64(), Some(e));
        let na = f["diffraction_limit"]["pupil"]["na_tangential"]
            .as_f64()
            .unwrap();
        let fwhm = f["fwhm_geomean_um"].as_f64().unwrap();
        let airy = 0.5145 * 0.532 / na;
        assert!(
            (fwhm - airy).abs() < 0.08 * airy,
            "{}: FWHM {fwhm} vs {airy}",
            f["angle_deg"]
        );
    }
    assert!((fields[1]["incidence_deg"].as_f64().unwrap() - 40.0).abs() < 0.1);
    // The same with each post as its cell (the default): at 0 deg the modulation frequencies
    // are low and hardly anything is lost; at 70 deg (40 deg in the substrate) the posts
    // modulate the tilted wave at about 1.9 cycles/um, sinc^2(0.22 x 1.9) = 0.55, and that
    // share of the focused light is all the image keeps. The budget stays a partition.
    let cell = quick_recipe(d, "[0.0, 70.0]", "[0.532]");
    let c = crate::util::metafab(
        d,
        &[
            "backsim",
            cell.to_str().unwrap(),
            "--out",
            "o",
            "--quiet",
            "--synthetic-library",
        ],
    );
    assert!(c.status.success(), "{}", String::from_utf8_lossy(&c.stderr));
    let vc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("o/backsim/mtf.json")).unwrap())
            .unwrap();
    assert!(vc["cell_model"].as_str().unwrap().starts_with("cell"));
    let (e_point, e_cell): (Vec<f64>, Vec<f64>) = fields
        .iter()
        .zip(vc["fields"].as_array().unwrap())
        .map(|(p, c)| {
            let b = &c["power"];
            let sum: f64 = [
                "substrate_cut",
                "outside_region",
                "post_loss",
                "sensor_cut",
                "evanescent",
                "cell_orders",
                "psf_window",
            ]
            .iter()
            .map(|k| b[*k].as_f64().unwrap())
            .sum();
            assert!(sum <= 1.0 + 1e-6 && sum > 0.98, "budget sums to {sum}: {b}");
            (
                p["efficiency"].as_f64().unwrap(),
                c["efficiency"].as_f64().unwrap(),
            )
        })
        .unzip();
    assert!(e_cell[0] > 0.97 * e_point[0], "{e_cell:?} vs {e_point:?}");
    let r70 = e_cell[1] / e_point[1];
    assert!((0.45..0.7).contains(&r70), "70 deg: cell/point {r70}");
    // The report's bookkeeping: units, cut-offs 2 NA / lambda, miss = 1 - efficiency, the
    // USAF 1951 group 8 element 3 target (322.5 lp/mm, 1.55 um lines, BRIEF).
    for f in fields {
        assert_eq!(f["wavelength_nm"].as_f64(), Some(532.0));
        let dl = &f["diffraction_limit"];
        for (cut, na) in [
            ("cutoff_tangential_cycles_per_mm", "na_tangential"),
            ("cutoff_sagittal_cycles_per_mm", "na_sagittal"),
        ] {
            let want = 2.0 * dl["pupil"][na].as_f64().unwrap() / 0.532 * 1e3;
            assert!((dl[cut].as_f64().unwrap() - want).abs() < 1e-9, "{cut}");
        }
        let e = f["efficiency"].as_f64().unwrap();
        assert!((f["miss_fraction"].as_f64().unwrap() - (1.0 - e)).abs() < 1e-12);
    }
    let usaf = &v["usaf"];
    assert!((usaf["lp_per_mm"].as_f64().unwrap() - 322.54).abs() < 0.01);
    assert!((usaf["line_width_um"].as_f64().unwrap() - 1.5502).abs() < 1e-3);
    assert_eq!(usaf["wavelength_nm"].as_f64(), Some(532.0));
    // Both contrasts of the on-axis PSF pass the 20 % criterion, and the pass flag says so.
    let (cv, ch) = (
        usaf["contrast_vertical"].as_f64().unwrap(),
        usaf["contrast_horizontal"].as_f64().unwrap(),
    );
    assert!(cv > 0.2 && ch > 0.2 && usaf["pass"] == true, "{usaf}");
    assert!(
        (cv - ch).abs() < 0.02,
        "on axis the two bar orientations agree: {cv} {ch}"
    );
    // Without masks the report says where the posts came from, with the synthetic library
    // and with a PDK library alike.
    assert!(v["warnings"][0]
        .as_str()
        .unwrap()
        .starts_with("posts from the design phase"));
    let pdk = d.join("pdk");
    std::fs::create_dir_all(&pdk).unwrap();
    std::fs::copy(
        crate::util::repo().join("pdk/rules.toml"),
        pdk.join("rules.toml"),
    )
    .unwrap();
    std::fs::copy(
        crate::util::repo().join("tests/data/library_synthetic7.json"),
        pdk.join("library_si_lowloss.json"),
    )
    .unwrap();
    std::fs::create_dir_all(d.join("p")).unwrap();
    std::fs::copy(d.join("o/design.json"), d.join("p/design.json")).unwrap();
    let out = crate::util::metafab(d, &["backsim", r, "--out", "p", "--pdk", "pdk", "--quiet"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let w: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("p/backsim/mtf.json")).unwrap())
            .unwrap();
    assert!(
        w["warnings"][0]
            .as_str()
            .unwrap()
            .starts_with("posts from the design phase"),
        "{}",
        w["warnings"]
    );
    // The on-axis image is at 0, the 70 deg image near the ray-traced height.
    assert!(fields[0]["image_height_um"].as_f64().unwrap().abs() < 0.5);
    let h70 = fields[1]["image_height_um"].as_f64().unwrap();
    let design: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("o/design.json")).unwrap()).unwrap();
    let traced = design["fields"]
        .as_array()
        .unwrap()
        .iter()
        .find(|f| f["angle_deg"].as_f64() == Some(70.0))
        .unwrap()["image_height_um"]
        .as_f64()
        .unwrap();
    assert!((h70 - traced).abs() < 2.0, "{h70} vs traced {traced}");
    // The window's centre: the chief ray by generalised Snell through the sensor layers, the
    // same ray the design stage traced (to 0.1 um).
    let chief = design["fields"]
        .as_array()
        .unwrap()
        .iter()
        .find(|f| f["angle_deg"].as_f64() == Some(70.0))
        .unwrap()["chief_ray_image_um"]
        .as_f64()
        .unwrap();
    let predicted = fields[1]["predicted_image_um"].as_f64().unwrap();
    assert!(
        (predicted - chief).abs() < 0.1,
        "predicted {predicted} vs chief ray {chief}"
    );
    assert!(v["usaf"]["contrast_vertical"].as_f64().unwrap() > 0.2);
    assert!(d.join("o/backsim/psf/psf_0p0deg_532nm.npy").exists());
    // NPY header is v1.0 and the shape matches.
    let npy = std::fs::read(d.join("o/backsim/psf/psf_0p0deg_532nm.npy")).unwrap();
    assert_eq!(&npy[..8], b"\x93NUMPY\x01\x00");
    let hl = u16::from_le_bytes([npy[8], npy[9]]) as usize;
    assert_eq!((10 + hl) % 64, 0);
    // compare-mtf: identical passes; a lowered tangential MTF fails with exit 3.
    let m = "o/backsim/mtf.json";
    let out = crate::util::metafab(d, &["compare-mtf", m, m, "--quiet"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut worse = v.clone();
    for p in worse["fields"][1]["mtf_tangential"].as_array_mut().unwrap() {
        let y = p[1].as_f64().unwrap();
        p[1] = serde_json::json!(y * 0.9);
    }
    std::fs::write(d.join("worse.json"), worse.to_string()).unwrap();
    let out = crate::util::metafab(
        d,
        &[
            "compare-mtf",
            m,
            "worse.json",
            "--tolerance",
            "0.02",
            "--quiet",
        ],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{err}");
    assert!(err.contains("MTF regressed"), "{err}");
    assert!(d.join("compare_mtf.json").exists() && d.join("compare_mtf.png").exists());
    // The lattice grid (Nyquist 1 / (2 p) = 2.273 / um) holds every propagating air-side
    // component down to lambda = 2 p = 0.44 um exactly, not below: warned at 0.43 only.
    for (wl, warned) in [("[0.44]", false), ("[0.43]", true)] {
        let rec = quick_recipe(d, "[0.0]", wl);
        let out = crate::util::metafab(
            d,
            &[
                "backsim",
                rec.to_str().unwrap(),
                "--out",
                "o",
                "--quiet",
                "--synthetic-library",
            ],
        );
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let r: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(d.join("o/backsim/mtf.json")).unwrap())
                .unwrap();
        let has = r["warnings"].as_array().unwrap().iter().any(|w| {
            w.as_str()
                .unwrap()
                .contains("does not hold every propagating")
        });
        assert_eq!(has, warned, "{wl}: {}", r["warnings"]);
    }
    // Bad input: a field beyond the design FOV, a wavelength outside the PDK tables.
    for (fields, wls, needle) in [
        ("[0.0, 75.0]", "[0.532]", "beyond the design field of view"),
        ("[0.0]", "[0.9]", "outside the PDK tables"),
        ("[0.0]", "[5.0]", "out of range (allowed: 0.2 to 2.0 um)"),
    ] {
        let bad = quick_recipe(d, fields, wls);
        let out = crate::util::metafab(
            d,
            &[
                "backsim",
                bad.to_str().unwrap(),
                "--out",
                "o",
                "--quiet",
                "--synthetic-library",
            ],
        );
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert!(err.contains(needle), "{err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
    }
}

#[test]
fn masks_that_do_not_match_the_pdk_are_refused() {
    use metafab::backsim::metasurface::{apply, check_source, post_table, DesignPosts};
    use metafab::design::EvenPhase;
    let lib = metafab::backsim::synthetic::synthetic_library();
    let mut src = DesignPosts::new(
        EvenPhase {
            norm_radius_um: 770.0,
            coefficients_rad: vec![-1000.0],
        },
        770.0,
        &lib,
    );
    src.pitch_um = 0.25;
    let e = check_source(&src, &lib).unwrap_err().to_string();
    assert!(e.contains("do not match the PDK"), "{e}");
    let table = post_table(&lib, 0.532, 0.0, metafab::pdk::Polarisation::Te);
    let mut field = vec![Complex64::new(1.0, 0.0); 4];
    let e = apply(&mut field, &[0, 1, 9, 2], &table)
        .unwrap_err()
        .to_string();
    assert!(e.contains("do not match the PDK"), "{e}");
}

#[test]
fn metafab_run_runs_every_stage_then_skips_unchanged_ones() {
    let dir = crate::util::tempdir();
    let d = dir.path();
    // A small lens (500 um metasurface, 10 deg half-FOV) and the test library as the PDK's.
    let pdk = d.join("pdk");
    std::fs::create_dir_all(&pdk).unwrap();
    std::fs::copy(
        crate::util::repo().join("pdk/rules.toml"),
        pdk.join("rules.toml"),
    )
    .unwrap();
    std::fs::copy(
        crate::util::repo().join("tests/data/library_synthetic7.json"),
        pdk.join("library_si_lowloss.json"),
    )
    .unwrap();
    let recipe = crate::resolve::chain_recipe(d, "pdk_dir = \"pdk\"\n");
    let r = recipe.to_str().unwrap();
    let args = ["run", r, "--out", "o", "--baseline", "none.json", "--quiet"];
    let first = crate::util::metafab(d, &args);
    let err = String::from_utf8_lossy(&first.stderr).to_string();
    // The small lens passes every check; with no baseline file the regression is skipped,
    // not failed.
    assert_eq!(first.status.code(), Some(0), "{err}");
    let rec: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("o/run.json")).unwrap()).unwrap();
    let stages: Vec<&str> = rec["stages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["stage"].as_str().unwrap())
        .collect();
    assert_eq!(
        stages,
        [
            "design",
            "layout",
            "verify",
            "backsim",
            "render",
            "predict",
            "compare-mtf"
        ]
    );
    assert!(rec["stages"].as_array().unwrap()[..6]
        .iter()
        .all(|s| s["ran"] == true));
    // The render the run ends with: this lens is simulated at one field, so no scene can be
    // placed; the stage says so and writes nothing.
    let render = &rec["stages"].as_array().unwrap()[4];
    let predict = &rec["stages"].as_array().unwrap()[5];
    assert!(
        predict["summary"].as_str().unwrap().starts_with("skipped")
            && !d.join("o/predict").exists(),
        "{predict}"
    );
    assert!(
        render["summary"].as_str().unwrap().starts_with("skipped") && !d.join("o/render").exists(),
        "{render}"
    );
    assert_eq!(rec["pass"], true);
    assert!(rec["stages"]
        .as_array()
        .unwrap()
        .iter()
        .all(|s| s["pass"] == true));
    // The stages' own reports: every post checked, no rule broken, the phase error of the
    // 7-level library near the quantisation limit 2 pi / (7 sqrt 12) = 0.259 rad.
    let drc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("o/drc.json")).unwrap()).unwrap();
    assert!(drc["posts_checked"].as_u64().unwrap() > 3_000_000);
    assert!(drc["violations"]
        .as_array()
        .unwrap()
        .iter()
        .all(|v| v["count"] == 0));
    let pe: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("o/phase_error.json")).unwrap())
            .unwrap();
    let rms = pe["rms_rad"].as_f64().unwrap();
    assert!((rms - 0.259).abs() < 0.03, "phase error rms {rms}");
    assert_eq!(pe["posts"], drc["posts_checked"]);
    assert_eq!(pe["posts_unmatched"], 0);
    let mtf: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("o/backsim/mtf.json")).unwrap())
            .unwrap();
    assert!(
        mtf["post_source"].as_str().unwrap().starts_with("GDS"),
        "{}",
        mtf["post_source"]
    );
    assert!(!mtf["warnings"].as_array().unwrap().iter().any(|w| w
        .as_str()
        .unwrap()
        .starts_with("posts from the design phase")));
    // Second run: nothing changed, every stage skipped, same exit code.
    let second = crate::util::metafab(d, &args);
    assert_eq!(second.status.code(), first.status.code());
    let rec: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("o/run.json")).unwrap()).unwrap();
    // (The render stage, having written nothing, looks at the bank again: a no-op here.)
    assert!(rec["stages"].as_array().unwrap()[..4]
        .iter()
        .all(|s| s["ran"] == false));
    // The baseline regression: comparing against its own output passes.
    std::fs::copy(d.join("o/backsim/mtf.json"), d.join("base.json")).unwrap();
    let third = crate::util::metafab(
        d,
        &[
            "run",
            r,
            "--out",
            "o",
            "--baseline",
            "base.json",
            "--quiet",
            "--json",
        ],
    );
    let out = String::from_utf8_lossy(&third.stdout);
    assert!(out.contains("worst |dMTF| 0.0000"), "{out}");
    // Masks that do not match the PDK: the same GDS against a library of other diameters.
    let pdk2 = d.join("pdk2");
    std::fs::create_dir_all(&pdk2).unwrap();
    std::fs::copy(pdk.join("rules.toml"), pdk2.join("rules.toml")).unwrap();
    let mut other = metafab::backsim::synthetic::synthetic_library();
    for (k, p) in other.posts.iter_mut().enumerate() {
        p.diameter_um = 0.085 + 0.013 * k as f64;
    }
    std::fs::write(
        pdk2.join("library_si_lowloss.json"),
        serde_json::to_string(&other).unwrap(),
    )
    .unwrap();
    let bad = crate::util::metafab(d, &["backsim", r, "--out", "o", "--pdk", "pdk2", "--quiet"]);
    let err = String::from_utf8_lossy(&bad.stderr);
    assert_eq!(bad.status.code(), Some(2), "{err}");
    assert!(err.contains("masks do not match the PDK"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
}

/// A small lens for engine-level tests: 40 um stop over 100 um of fused silica, a quadratic
/// phase focusing through 100 um of air, 10 um of cover glass and 10 um of air.
fn small_setup(pol: metafab::backsim::options::Polarisations) -> metafab::backsim::engine::Setup {
    use metafab::material::Material;
    let f = 100.0 + 10.0 / 1.4607 + 10.0;
    let r0 = 60.0;
    let k = std::f64::consts::TAU / 0.532;
    metafab::backsim::engine::Setup {
        aperture_radius_um: 20.0,
        substrate_um: 100.0,
        substrate: Material::fused_silica(),
        air_gap_um: 100.0,
        cover_um: 10.0,
        cover: Material::fused_silica(),
        cover_to_pixels_um: 10.0,
        metasurface_radius_um: r0,
        phase: metafab::design::EvenPhase {
            norm_radius_um: r0,
            coefficients_rad: vec![-k * r0 * r0 / (2.0 * f)],
        },
        pitch_um: 0.22,
        options: metafab::backsim::BacksimOptions {
            fields_deg: vec![0.0, 15.0],
            wavelengths_um: vec![0.532],
            psf_half_width_um: 8.0,
            polarisations: pol,
            ..Default::default()
        },
    }
}

fn simulate_small(
    pol: metafab::backsim::options::Polarisations,
    lib: &metafab::pdk::Library,
    angle_deg: f64,
) -> metafab::backsim::engine::CaseResult {
    use metafab::backsim::engine::{simulate, Buffers};
    use metafab::backsim::metasurface::DesignPosts;
    let setup = small_setup(pol);
    let sampling = setup.sampling().unwrap();
    let src = DesignPosts::new(setup.phase.clone(), setup.metasurface_radius_um, lib);
    let mut buf = Buffers::new(sampling.n);
    simulate(
        &setup,
        &sampling,
        lib,
        &src,
        angle_deg,
        0.532,
        &mut FftPlanner::new(),
        &mut buf,
    )
    .unwrap()
}

#[test]
fn unpolarised_light_is_the_mean_of_the_te_and_tm_runs() {
    use metafab::backsim::options::Polarisations;
    // The synthetic library with TM made clearly different from TE: 0.6 of the amplitude and
    // a phase error growing with the post index, so the TM image is dimmer and aberrated.
    let mut lib = metafab::backsim::synthetic::synthetic_library();
    for (k, post) in lib.table.tm.iter_mut().enumerate() {
        let z = Complex64::from_polar(0.6, 0.4 * k as f64);
        for w in post.iter_mut() {
            for t in w.iter_mut() {
                let v = Complex64::new(t[0], t[1]) * z;
                *t = [v.re, v.im];
            }
        }
    }
    for angle in [0.0, 15.0] {
        let te = simulate_small(Polarisations::Te, &lib, angle);
        let tm = simulate_small(Polarisations::Tm, &lib, angle);
        let both = simulate_small(Polarisations::Both, &lib, angle);
        // The runs really differ (else the test proves nothing).
        assert!(
            tm.peak < 0.7 * te.peak,
            "{angle} deg: TM {} TE {}",
            tm.peak,
            te.peak
        );
        // Intensities add: the unpolarised PSF is the mean of the two, sample by sample.
        let peak = te.psf.intensity.iter().cloned().fold(0.0, f64::max);
        let err = both
            .psf
            .intensity
            .iter()
            .zip(te.psf.intensity.iter().zip(&tm.psf.intensity))
            .map(|(b, (e, m))| (b - 0.5 * (e + m)).abs())
            .fold(0.0, f64::max);
        assert!(err < 1e-12 * peak, "{angle} deg: max |I_both - mean| {err}");
        // And so do the powers of the budget that are linear in intensity.
        let mean = |f: fn(&metafab::backsim::engine::CaseResult) -> f64| 0.5 * (f(&te) + f(&tm));
        for (name, get) in [
            (
                "post_loss",
                (|c| c.budget.post_loss) as fn(&metafab::backsim::engine::CaseResult) -> f64,
            ),
            ("psf_window", |c| c.budget.psf_window),
            ("zero_order", |c| c.budget.zero_order),
            ("sensor_cut", |c| c.budget.sensor_cut),
        ] {
            assert!(
                (get(&both) - mean(get)).abs() < 1e-12,
                "{angle} deg {name}: {} vs {}",
                get(&both),
                mean(get)
            );
        }
    }
}

#[test]
fn the_diffraction_limit_of_each_field_is_its_closed_form_at_its_own_cut_off() {
    use metafab::backsim::mtf::{diffraction_mtf, effective_pupil, mtf_curve};
    use metafab::backsim::options::Polarisations;
    let lib = metafab::backsim::synthetic::synthetic_library();
    let setup = small_setup(Polarisations::Te);
    for angle in [0.0, 15.0] {
        let c = simulate_small(Polarisations::Te, &lib, angle);
        // The effective pupil from the geometry, independently of the engine: the aperture's
        // shadow (radius a at the chief-ray hit) seen from the image point.
        let layers = setup.sensor_layers(0.532).unwrap();
        let p = effective_pupil(&layers, c.chief_ray_hit_um, 20.0, c.image_height_um);
        assert!(
            (p.na_tangential - c.pupil.na_tangential).abs() < 1e-3,
            "{angle}: {p:?} vs {:?}",
            c.pupil
        );
        assert!((p.na_sagittal - c.pupil.na_sagittal).abs() < 1e-3);
        // Paraxial on-axis check: NA = a / f' for the stop radius a over the reduced distance
        // (tan -> sin at this NA 0.17 to 2 %).
        if angle == 0.0 {
            let f = 100.0 + 10.0 / 1.4607 + 10.0;
            let na = (20.0f64 / f).atan().sin();
            assert!(
                (c.pupil.na_tangential - na).abs() < 0.02 * na,
                "{} vs {na}",
                c.pupil.na_tangential
            );
            assert!((c.pupil.na_tangential - c.pupil.na_sagittal).abs() < 1e-9);
        }
        for (curve, na) in [
            (&c.dl_tangential, c.pupil.na_tangential),
            (&c.dl_sagittal, c.pupil.na_sagittal),
        ] {
            let vc = 2.0 * na / 0.532 * 1e3;
            // Zero from the cut-off on, 0.3910 at half of it, 1 at 0.
            assert!(
                curve.last().unwrap()[0] >= vc,
                "curve ends before the cut-off"
            );
            for &[v, m] in curve.iter() {
                assert!(
                    (m - diffraction_mtf(v, vc)).abs() < 1e-12,
                    "{angle} deg at {v}: {m}"
                );
                if v >= vc {
                    assert_eq!(m, 0.0);
                }
            }
            let s: f64 = 0.5;
            let half = (2.0 / std::f64::consts::PI) * (s.acos() - s * (1.0 - s * s).sqrt());
            assert!((diffraction_mtf(0.5 * vc, vc) - half).abs() < 1e-15);
            assert!((half - 0.391002).abs() < 1e-6);
        }
        // Incoherent imaging passes no frequency beyond the pupil's cut-off: past it only
        // the PSF window's truncation (a sinc of width 1 / 16 um = 62 cycles/mm) leaks.
        for (tangential, na) in [(true, c.pupil.na_tangential), (false, c.pupil.na_sagittal)] {
            let vc = 2.0 * na / 0.532 * 1e3;
            let freqs: Vec<f64> = (0..40).map(|k| vc + 100.0 + 20.0 * k as f64).collect();
            let beyond = mtf_curve(&c.psf, tangential, &freqs)
                .iter()
                .map(|p| p[1])
                .fold(0.0, f64::max);
            eprintln!("{angle} deg: largest MTF past the cut-off {vc:.0} + 100 c/mm: {beyond:.4}");
            assert!(
                beyond < 0.005,
                "{angle} deg: MTF {beyond} beyond the cut-off {vc}"
            );
        }
    }
}

/// A hard-edged disc (no taper): its angular spectrum falls off slowly, so much of its power
/// leaves at wide angles.
fn hard_disc(grid: &Grid, radius: f64) -> Vec<Complex64> {
    let n = grid.n;
    let mut u = vec![Complex64::new(0.0, 0.0); n * n];
    for j in 0..n {
        for i in 0..n {
            if grid.x(i).hypot(grid.y(j)) <= radius {
                u[j * n + i] = Complex64::new(1.0, 0.0);
            }
        }
    }
    u
}

#[test]
fn band_limit_removes_real_wide_angle_power_and_keeps_the_region_exact() {
    // A 4 um hard-edged disc over 60 um on a 64 um window: components steeper than 41 deg
    // walk beyond W - a - b = 52 um and would wrap into the region of interest (|x|, |y| <=
    // 10 um). The band limit drops them (they land outside the window in reality), so the
    // kept field matches the direct Rayleigh-Sommerfeld sum there; without the limit the
    // wrapped components corrupt it.
    let g = grid(256, 0.0);
    let (a, b, z) = (2.0, 10.0, 60.0);
    let src = hard_disc(&g, a);
    let bl = BandLimit {
        offset_um: [0.0, 0.0],
        half_range_um: [g.width_um() - a - b; 2],
    };
    let pts = region(0.0, b, g.pitch_um);
    let exact = rs_field(&src, &g, WL, 1.0, z, &pts);
    let mut tmp = vec![Complex64::new(0.0, 0.0); g.n * g.n];
    let mut u = src.clone();
    let acc = plan(g, z, Method::BandLimited(bl))
        .propagate(&mut u, &mut tmp)
        .unwrap();
    let p_in = metafab::backsim::propagate::power(&src, g.pitch_um);
    let p_out = metafab::backsim::propagate::power(&u, g.pitch_um);
    // The limit removes real power, and exactly what it counts.
    assert!(acc.power_aliased > 0.01 * p_in, "{acc:?}");
    assert!(
        (p_out - acc.power_kept).abs() < 1e-10 * p_in,
        "out {p_out} kept {}",
        acc.power_kept
    );
    let bl_err = rel_err(
        &pts.iter()
            .map(|&(x, y)| sample(&u, &g, x, y))
            .collect::<Vec<_>>(),
        &exact,
    );
    let mut v = src.clone();
    p_unchecked(&g, z).propagate(&mut v, &mut tmp).unwrap();
    let plain_err = rel_err(
        &pts.iter()
            .map(|&(x, y)| sample(&v, &g, x, y))
            .collect::<Vec<_>>(),
        &exact,
    );
    eprintln!(
        "hard disc: aliased power {:.3e}, BL-ASM err {bl_err:.2e}, plain ASM err {plain_err:.2e}",
        acc.power_aliased / p_in
    );
    // The hard cut of the spectrum at the band edge rings (9e-3 measured, against 1e-3 for
    // the tapered disc above); the wrapped light of plain ASM is six times that.
    assert!(bl_err < 1.5e-2, "band-limited error {bl_err}");
    assert!(
        plain_err > 3.0 * bl_err,
        "plain {plain_err} vs band-limited {bl_err}"
    );
}

/// A PSF on an m x m grid from a function of (x, y).
fn psf_of(
    m: usize,
    pitch: f64,
    cx: f64,
    f: impl Fn(f64, f64) -> f64,
) -> metafab::backsim::psf::Psf {
    let mut p = metafab::backsim::psf::Psf {
        m,
        pitch_um: pitch,
        cx_um: cx,
        cy_um: 0.0,
        intensity: vec![0.0; m * m],
    };
    for j in 0..m {
        for i in 0..m {
            p.intensity[j * m + i] = f(p.x(i), p.y(j));
        }
    }
    p
}

#[test]
fn spot_figures_are_exact_on_known_spots() {
    use metafab::backsim::efficiency::{power_in_disc, spot_figures};
    let (m, pitch, cx) = (101, 0.1, 30.0);
    // A paraboloid cap 1 - ((x - x0)^2 + (y - y0)^2) / s^2 off the grid points: the 3 x 3
    // refinement of the peak is exact for a paraboloid (peak 1 at (x0, y0)), and so are the
    // FWHM's cuts (quadratic across rows at the peak's offset, cubic through the crossing):
    // both widths are the diameter of the I > 1/2 disc, 2 s / sqrt 2, to rounding.
    let (x0, y0, s) = (cx + 0.437, -0.268, 1.2);
    let para = psf_of(m, pitch, cx, |x, y| {
        (1.0 - ((x - x0).powi(2) + (y - y0).powi(2)) / (s * s)).max(0.0)
    });
    let f = spot_figures(&para);
    assert!((f.peak - 1.0).abs() < 1e-12, "{f:?}");
    assert!(
        (f.peak_x_um - x0).abs() < 1e-9 && (f.peak_y_um - y0).abs() < 1e-9,
        "{f:?}"
    );
    let fwhm = 2.0 * s / 2f64.sqrt();
    for w in [f.fwhm_tangential_um, f.fwhm_sagittal_um, f.fwhm_um] {
        assert!((w - fwhm).abs() < 1e-9, "{w} vs {fwhm}: {f:?}");
    }
    // Centroid of a spot symmetric about x0 is x0 (the 3 FWHM disc holds all of it).
    assert!((f.centroid_x_um - x0).abs() < 1e-3, "{}", f.centroid_x_um);
    // A dim satellite cap (height 0.3 < 1/2: FWHM and peak unchanged) 2.5 um to the right,
    // inside the 3 FWHM disc: the centroid moves to the volume-weighted mean position.
    let (h2, s2, d2) = (0.3, 0.5, 2.5);
    let sat = psf_of(m, pitch, cx, |x, y| {
        (1.0 - ((x - x0).powi(2) + (y - y0).powi(2)) / (s * s)).max(0.0)
            + h2 * (1.0 - ((x - x0 - d2).powi(2) + (y - y0).powi(2)) / (s2 * s2)).max(0.0)
    });
    let g = spot_figures(&sat);
    assert_eq!((g.peak, g.fwhm_um), (f.peak, f.fwhm_um));
    let (v1, v2) = (s * s, h2 * s2 * s2); // volumes / (pi / 2)
    let want = x0 + d2 * v2 / (v1 + v2);
    assert!(
        (g.centroid_x_um - want).abs() < 2e-3,
        "{} vs {want}",
        g.centroid_x_um
    );
    // Power in a disc: the whole cap (volume pi s^2 / 2) for a large radius, a quarter of the
    // area's worth inside r = s / 2 (volume of the cap above r: pi s^2 / 2 (1 - (1 - r^2/s^2)^2)).
    let total = power_in_disc(&para, x0, y0, 10.0);
    let v = std::f64::consts::PI * s * s / 2.0;
    assert!((total - v).abs() < 2e-3 * v, "{total} vs {v}");
    assert!((total - para.power()).abs() < 1e-12 * v);
    let r = 0.5 * s;
    let inner = power_in_disc(&para, x0, y0, r);
    let want = v * (1.0 - (1.0 - r * r / (s * s)).powi(2));
    assert!((inner - want).abs() < 0.02 * want, "{inner} vs {want}");
    // A peak on the window's edge is taken as sampled (no refinement reaches outside).
    let edge = psf_of(m, pitch, cx, |x, y| x - cx - y * y);
    let f = spot_figures(&edge);
    assert_eq!(f.peak, edge.x(m - 1) - cx);
    assert_eq!(f.peak_x_um, edge.x(m - 1));
    assert_eq!(f.peak_y_um, 0.0);
    // And on its last row.
    let top = psf_of(m, pitch, cx, |x, y| y - (x - cx).powi(2));
    let f = spot_figures(&top);
    assert_eq!(f.peak, top.y(m - 1));
    assert_eq!((f.peak_x_um, f.peak_y_um), (cx, top.y(m - 1)));
}

/// The FWHM of a sampled Airy pattern: I(v) = (2 J1(v) / v)^2, v = 2 pi NA r / lambda, is 1/2
/// at v_h = 1.6163 (found here by bisection), so FWHM = 2 v_h lambda / (2 pi NA) = 0.5145
/// lambda / NA = 1.029 lambda / (2 NA). Sampled at the lattice pitch 0.22 um (about 6.5 samples
/// per FWHM at NA 0.19) with the spot at 36 sub-sample offsets, the interpolated cuts are within
/// 0.2 % of it at every offset, while the count of samples above half maximum (the estimator
/// before) is off by more than 2 % at some and moves by whole samples' area.
#[test]
fn the_interpolated_fwhm_of_a_sampled_airy_pattern_is_exact_at_any_sub_sample_offset() {
    use metafab::backsim::efficiency::{fwhm_sample_count_um, spot_figures};
    let wl = 0.532;
    let (mut lo, mut hi) = (1.0, 2.5);
    for _ in 0..60 {
        let v = 0.5 * (lo + hi);
        if (2.0 * bessel_j1(v) / v).powi(2) > 0.5 {
            lo = v;
        } else {
            hi = v;
        }
    }
    let v_h = 0.5 * (lo + hi);
    assert!((v_h - 1.61634).abs() < 1e-4, "{v_h}");
    for na in [0.1903, 0.25] {
        let exact = 2.0 * v_h * wl / (TAU * na);
        let (mut worst, mut worst_count, mut counts) = (0.0f64, 0.0f64, Vec::new());
        for a in 0..6 {
            for b in 0..6 {
                let (x0, y0) = (0.1 * a as f64 * 0.22, 0.1 * b as f64 * 0.22);
                let psf = psf_of(41, 0.22, 0.0, |x, y| {
                    let v = TAU * na * (x - x0).hypot(y - y0) / wl;
                    if v < 1e-9 {
                        1.0
                    } else {
                        (2.0 * bessel_j1(v) / v).powi(2)
                    }
                });
                let f = spot_figures(&psf);
                for w in [f.fwhm_tangential_um, f.fwhm_sagittal_um, f.fwhm_um] {
                    worst = worst.max((w - exact).abs() / exact);
                }
                let count = fwhm_sample_count_um(&psf, 0.5 * f.peak);
                worst_count = worst_count.max((count - exact).abs() / exact);
                counts.push(count);
            }
        }
        counts.sort_by(f64::total_cmp);
        counts.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
        eprintln!(
            "Airy NA {na}: FWHM {exact:.4} um; interpolated cuts worst {:.3} %, sample count worst {:.2} % (values {counts:.4?})",
            100.0 * worst,
            100.0 * worst_count
        );
        assert!(worst < 2e-3, "NA {na}: interpolated FWHM off by {worst}");
        assert!(
            worst_count > 0.02 && counts.len() > 2,
            "NA {na}: the sample count was expected to jump: {worst_count} {counts:?}"
        );
    }
}

#[test]
fn the_window_is_the_smallest_even_fft_size_that_holds_the_beam() {
    use metafab::backsim::options::Polarisations;
    use metafab::backsim::propagate::fft_size;
    // Documented sizing (engine::Setup::sampling): W >= a + b + 2 m (substrate step, source a,
    // region b = a + m) and W >= 2 b + b_psf + m (sensor step), m = max(10, 2 sqrt(lambda d / n)).
    let setup = small_setup(Polarisations::Te);
    let s = setup.sampling().unwrap();
    let n_sub = setup.substrate.n(0.532).unwrap();
    let m = (2.0 * (0.532 * 100.0 / n_sub).sqrt()).max(10.0);
    let (a, b) = (20.0, 20.0 + m);
    let need = (a + b + 2.0 * m).max(2.0 * b + 8.0 + m);
    let k = (need / 0.22).ceil() as usize;
    let want = fft_size(k) + fft_size(k) % 2;
    assert_eq!(s.n, want, "need {need} um");
    assert_eq!(s.n % 2, 0);
    assert!(s.window_um >= need && (s.window_um - s.n as f64 * 0.22).abs() < 1e-12);
    assert!((s.metasurface_half_width_um - b).abs() < 1e-12);
    assert!((s.grid_nyquist_per_um - 0.5 / 0.22).abs() < 1e-12);
    assert!((s.air_band_per_um - 1.0 / 0.532).abs() < 1e-12);
}

#[test]
fn power_budget_is_a_partition_and_the_landing_map_finds_the_image() {
    use metafab::backsim::options::Polarisations;
    let lib = metafab::backsim::synthetic::synthetic_library();
    for angle in [0.0, 15.0] {
        let c = simulate_small(Polarisations::Te, &lib, angle);
        let b = c.budget;
        // Power through the aperture: the sampled disc of radius 20 um (unit amplitude).
        // Power through the aperture: the clipped unit wave has amplitude = the pixel's area
        // coverage, so the sampled power is sum cover^2 p^2 (0.4 % below pi a^2 here); the
        // coverage computed here independently by 32 x 32 supersampling on the lattice.
        let (a, p) = (20.0f64, 0.22f64);
        let k = (a / p).ceil() as i64 + 1;
        let ss = 32;
        let mut want = 0.0;
        for j in -k..=k {
            for i in -k..=k {
                let mut c = 0;
                for u in 0..ss {
                    for v in 0..ss {
                        let x = (i as f64 + (u as f64 + 0.5) / ss as f64 - 0.5) * p;
                        let y = (j as f64 + (v as f64 + 0.5) / ss as f64 - 0.5) * p;
                        if x * x + y * y <= a * a {
                            c += 1;
                        }
                    }
                }
                want += (c as f64 / (ss * ss) as f64).powi(2) * p * p;
            }
        }
        assert!(
            (b.aperture - want).abs() < 1e-4 * want,
            "{angle}: aperture power {} vs {want} (pi a^2 = {})",
            b.aperture,
            std::f64::consts::PI * a * a
        );
        // Every fraction in [0, 1]; what reaches the PSF window is at most what is left after
        // every counted loss, and the focal disc is part of the window.
        for (name, v) in [
            ("substrate_cut", b.substrate_cut),
            ("outside_region", b.outside_region),
            ("post_loss", b.post_loss),
            ("zero_order", b.zero_order),
            ("sensor_cut", b.sensor_cut),
            ("evanescent", b.evanescent),
            ("psf_window", b.psf_window),
            ("focal_disc", b.focal_disc),
        ] {
            assert!((0.0..=1.0).contains(&v), "{angle} deg {name} = {v}");
        }
        let left =
            1.0 - b.substrate_cut - b.outside_region - b.post_loss - b.sensor_cut - b.evanescent;
        assert!(
            b.psf_window <= left + 1e-9,
            "{angle}: window {} > left {left}",
            b.psf_window
        );
        assert!(
            b.psf_window > 0.9 * left,
            "{angle}: window {} of {left}",
            b.psf_window
        );
        assert!(b.focal_disc <= b.psf_window && b.focal_disc > 0.8 * b.psf_window);
        assert!((b.psf_window - c.psf.power() / b.aperture).abs() < 1e-12);
        // Post loss = 1 - T of the synthetic TE table at the substrate incidence (the bare
        // sites outside the 60 um metasurface are not lit).
        let t = 0.95 * (1.0 - 0.35 * c.incidence_deg.to_radians().sin().powi(2));
        let region = 1.0 - b.substrate_cut - b.outside_region;
        assert!(
            (b.post_loss - region * (1.0 - t)).abs() < 0.01,
            "{angle}: {} vs {}",
            b.post_loss,
            region * (1.0 - t)
        );
        // The landing map holds every propagating component after the metasurface, and its
        // brightest bin contains the image.
        let l = &c.landing;
        let total: f64 = l.power.iter().sum();
        let after = b.aperture * (region - b.post_loss - b.evanescent - b.cell_orders);
        assert!(
            (total - after).abs() < 1e-9 * after,
            "{angle}: map {total} vs {after}"
        );
        let k = (0..l.power.len())
            .max_by(|&i, &j| l.power[i].total_cmp(&l.power[j]))
            .unwrap();
        let (bx, by) = (k % l.nx, k / l.nx);
        let x = c.image_height_um;
        assert!(
            x >= l.x0_um + bx as f64 * l.bin_um && x < l.x0_um + (bx + 1) as f64 * l.bin_um,
            "{angle}: image {x} not in bin {bx}"
        );
        assert!(
            0.0 >= l.y0_um + by as f64 * l.bin_um && 0.0 < l.y0_um + (by + 1) as f64 * l.bin_um
        );
        // The window was centred where the chief ray lands: the image is within 2 um of the
        // prediction.
        assert!(
            (c.predicted_image_um - x).abs() < 2.0,
            "{angle}: predicted {} vs {x}",
            c.predicted_image_um
        );
    }
}

#[test]
fn design_posts_pick_the_nearest_phase_on_the_circle() {
    use metafab::backsim::metasurface::{DesignPosts, PostSource, NO_POST};
    let lib = metafab::backsim::synthetic::synthetic_library();
    // phi = c (r / p)^2: site (1, 0) sees c, site (2, 0) 4 c; the centre 0.
    let step = std::f64::consts::TAU / 7.0;
    for (c, want1) in [
        (3.0 * step - 0.1, 3u8),
        (3.0 * step + 0.1, 3),
        (6.0 * step + 0.5, 0),
        (-0.2, 0),
        (-0.5 * step - 0.05, 6),
    ] {
        let src = DesignPosts::new(
            metafab::design::EvenPhase {
                norm_radius_um: 0.22,
                coefficients_rad: vec![c],
            },
            0.5,
            &lib,
        );
        let mut out = vec![0u8; 9];
        src.fill(-1, -1, 3, &mut out).unwrap();
        assert_eq!(out[4], 0, "centre");
        assert_eq!(out[5], want1, "phase {c}: site (1, 0)");
        assert_eq!(out[3], want1, "phase {c}: site (-1, 0)");
        // Corners at r = p sqrt 2 = 0.311 um are inside the 0.5 um radius too.
        assert_ne!(out[0], NO_POST);
        let mut far = vec![0u8; 1];
        src.fill(3, 0, 1, &mut far).unwrap();
        assert_eq!(
            far[0], NO_POST,
            "site (3, 0) at 0.66 um is outside the 0.5 um disc"
        );
    }
}

#[test]
fn usaf_contrast_of_a_point_and_of_a_gaussian_blur() {
    use metafab::backsim::usaf::{contrast, usaf_lp_per_mm};
    assert!((usaf_lp_per_mm(8, 3) - 2f64.powf(8.0 + 2.0 / 6.0)).abs() < 1e-12);
    assert_eq!(usaf_lp_per_mm(0, 1), 1.0);
    assert!((usaf_lp_per_mm(1, 1) - 2.0).abs() < 1e-12);
    let lp = usaf_lp_per_mm(8, 3);
    let w = 1e3 / (2.0 * lp); // 1.55 um bars
                              // A point PSF images the target perfectly: bars 1, gaps 0, contrast 1.
    let (m, pitch) = (81, 0.05);
    let mut point = psf_of(m, pitch, 0.0, |_, _| 0.0);
    point.intensity[(m / 2) * m + m / 2] = 1.0;
    assert!((contrast(&point, lp, true) - 1.0).abs() < 1e-12);
    assert!((contrast(&point, lp, false) - 1.0).abs() < 1e-12);
    // A Gaussian blur of sigma 0.6 um: the image across the bars is the 1D convolution of the
    // three-bar profile with the Gaussian (the bars are 5 w long: the other direction only
    // scales both the bar and the gap values by the same factor, to 1e-3); computed here by a
    // direct Simpson quadrature.
    let sigma = 0.6;
    let g = psf_of(m, pitch, 0.0, |x, y| {
        (-(x * x + y * y) / (2.0 * sigma * sigma)).exp()
    });
    let gauss_mass = |a: f64, b: f64| {
        let n = 2000;
        let h = (b - a) / n as f64;
        let f = |t: f64| (-(t * t) / (2.0 * sigma * sigma)).exp();
        let mut s = f(a) + f(b);
        for k in 1..n {
            s += f(a + k as f64 * h) * if k % 2 == 1 { 4.0 } else { 2.0 };
        }
        s * h / 3.0
    };
    let image = |u: f64| -> f64 {
        [-2.0, 0.0, 2.0]
            .iter()
            .map(|&c| gauss_mass(u - (c * w + 0.5 * w), u - (c * w - 0.5 * w)))
            .sum()
    };
    let imax = (image(-2.0 * w) + image(0.0) + image(2.0 * w)) / 3.0;
    let imin = (image(-w) + image(w)) / 2.0;
    let want = (imax - imin) / (imax + imin);
    let (cv, ch) = (contrast(&g, lp, true), contrast(&g, lp, false));
    eprintln!("USAF 8-3 through a sigma {sigma} um Gaussian: {cv:.4} / {ch:.4}, direct {want:.4}");
    assert!((cv - want).abs() < 5e-3, "{cv} vs {want}");
    assert!(
        (cv - ch).abs() < 1e-12,
        "a circular blur gives equal contrasts"
    );
    assert!(want > 0.2 && want < 0.9);
}

#[test]
fn mtf50_of_the_diffraction_limit() {
    use metafab::backsim::mtf::{diffraction_mtf, mtf50};
    // MTF_DL(s) = 0.5 at s = 0.40397 (solved by bisection here), so MTF50 = 0.40397 v_c.
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if diffraction_mtf(mid, 1.0) > 0.5 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    assert!((lo - 0.40397).abs() < 1e-4, "{lo}");
    let vc = 628.0;
    let curve: Vec<[f64; 2]> = (0..=70)
        .map(|k| 10.0 * k as f64)
        .map(|v| [v, diffraction_mtf(v, vc)])
        .collect();
    let m = mtf50(&curve).unwrap();
    // Linear interpolation between 10 cycles/mm samples of a nearly straight curve.
    assert!((m - lo * vc).abs() < 0.1, "{m} vs {}", lo * vc);
    assert_eq!(
        mtf50(&curve[..20]),
        None,
        "the curve above 0.5 everywhere has no MTF50"
    );
}

/// A 1 um glass layer (the first order of a 3-level stair, 2.27 / 1.5 cycles/um, propagates)
/// under a band limit that keeps the whole window.
fn glass_plan(g: Grid, cells: Option<metafab::backsim::propagate::asm::Cells>) -> AsmPlan {
    AsmPlan::new(
        AsmSpec {
            grid: g,
            wavelength_um: WL,
            layers: vec![Layer {
                thickness_um: 1.0,
                index: 1.46,
            }],
            method: Method::BandLimited(BandLimit {
                offset_um: [0.0, 0.0],
                half_range_um: [g.width_um() / 2.0; 2],
            }),
            alias_tolerance: 0.0,
            cell_um: cells,
        },
        &mut FftPlanner::new(),
    )
    .unwrap()
}

/// The post as its cell: an N-level stair grating (one lattice cell per level, phases
/// 2 pi k / N) is piecewise constant, and its first-order efficiency is the classical
/// sinc^2(1 / N) (0.684, 0.811, 0.935 for N = 3, 4, 7); the rest of the power is in the
/// lattice's higher orders. The cell model's accounting must give exactly that, and a brute-force
/// direct sum over m x m sub-samples per cell must converge to it as 1 / m^2. The point-sample
/// model puts all the power in the first order (efficiency 1).
///
/// Then the same stairs under an oblique incident wave, the way the lens works at wide field:
/// the posts multiply whole cells of the tilted wave, so the share kept is sinc^2 of the
/// modulation's frequency (output minus incident), which a brute-force direct sum confirms.
#[test]
fn a_stair_grating_keeps_exactly_the_cells_zero_order_share() {
    use metafab::backsim::propagate::asm::cell_factor;
    let p = 0.22;
    for levels in [3usize, 4, 7] {
        let n = levels * 32;
        let g = Grid {
            n,
            pitch_um: p,
            cx_um: 0.0,
            cy_um: 0.0,
        };
        let field: Vec<Complex64> = (0..n * n)
            .map(|k| Complex64::from_polar(1.0, TAU * ((k % n) % levels) as f64 / levels as f64))
            .collect();
        let exact = (PI / levels as f64).sin().powi(2) / (PI / levels as f64).powi(2);
        assert!((cell_factor(p, 1.0 / (levels as f64 * p), 0.0).powi(2) - exact).abs() < 1e-15);
        let cells = metafab::backsim::propagate::asm::Cells {
            side_um: p,
            carrier_per_um: [0.0, 0.0],
        };
        for (cell, want) in [(Some(cells), exact), (None, 1.0)] {
            let plan = glass_plan(g, cell);
            let mut u = field.clone();
            let mut tmp = vec![Complex64::new(0.0, 0.0); n * n];
            let acc = plan.propagate(&mut u, &mut tmp).unwrap();
            let kept = acc.power_kept / acc.power_in;
            assert!(
                (kept - want).abs() < 1e-9,
                "N = {levels}, cell {cell:?}: kept {kept}"
            );
            assert!(
                (acc.power_cell_orders / acc.power_in - (1.0 - want)).abs() < 1e-9,
                "{acc:?}"
            );
            // Power is conserved by the transfer function: what arrives is what was kept.
            let out = metafab::backsim::propagate::power(&u, p);
            assert!(
                (out / acc.power_in - want).abs() < 1e-9,
                "N = {levels}: {out}"
            );
        }
        // Brute force: the first order of the same stairs sampled m times per cell, by a
        // direct sum over one period, converges to sinc^2(1 / N) as 1 / m^2.
        let mut errs = Vec::new();
        for m in [2usize, 4, 8, 16] {
            let nm = levels * m;
            let a: Complex64 = (0..nm)
                .map(|s| {
                    let level = (s / m) as f64;
                    Complex64::from_polar(1.0, TAU * level / levels as f64)
                        * Complex64::from_polar(1.0, -TAU * s as f64 / nm as f64)
                })
                .sum::<Complex64>()
                / nm as f64;
            errs.push((a.norm_sqr() - exact).abs());
        }
        for w in errs.windows(2) {
            let ratio = w[0] / w[1];
            assert!(
                (ratio - 4.0).abs() < 0.2,
                "N = {levels}: errors {errs:?} not 1/m^2"
            );
        }
        assert!(errs[3] < 2e-3, "N = {levels}: {errs:?}");
    }
    // A wave incident at 1.5 cycles/um meets stairs that take it back to 1.5 - 1 / (3 p)
    // = -0.015 cycles/um (nearly normal out): kept share sinc^2(1 / 3), not sinc^2 of the
    // output frequency (which is ~1).
    let (levels, n) = (3usize, 96usize);
    let g = Grid {
        n,
        pitch_um: p,
        cx_um: 0.0,
        cy_um: 0.0,
    };
    let f_in = 7.0 / g.width_um() * 4.0; // a grid frequency: 28 / (96 * 0.22) = 1.326
    let f_mod = -1.0 / (levels as f64 * p);
    let sample = |x: f64, level: usize| {
        Complex64::from_polar(1.0, TAU * f_in * x)
            * Complex64::from_polar(1.0, -TAU * level as f64 / levels as f64)
    };
    let field: Vec<Complex64> = (0..n * n)
        .map(|k| sample(g.x(k % n), (k % n) % levels))
        .collect();
    let cells = metafab::backsim::propagate::asm::Cells {
        side_um: p,
        carrier_per_um: [f_in, 0.0],
    };
    let plan = glass_plan(g, Some(cells));
    let mut u = field;
    let mut tmp = vec![Complex64::new(0.0, 0.0); n * n];
    let acc = plan.propagate(&mut u, &mut tmp).unwrap();
    let kept = acc.power_kept / acc.power_in;
    // Brute force: the cell field (tilted wave times the cell's constant modulation), sampled
    // 64 times per cell over one period, projected on the output frequency f_in + f_mod.
    let m = 64usize;
    let nm = levels * m;
    let a: Complex64 = (0..nm)
        .map(|s| {
            let x = (s as f64 + 0.5) * p / m as f64;
            sample(x, s / m) * Complex64::from_polar(1.0, -TAU * (f_in + f_mod) * x)
        })
        .sum::<Complex64>()
        / nm as f64;
    let brute = a.norm_sqr();
    let exact = (PI / 3.0).sin().powi(2) / (PI / 3.0).powi(2);
    assert!(
        (brute - exact).abs() < 1e-4,
        "brute force {brute} vs {exact}"
    );
    assert!(
        (kept - exact).abs() < 1e-9,
        "cell model kept {kept} vs {exact}"
    );
}

/// `--ideal N`: the design on N unit-amplitude levels, written beside (not over) the masks'
/// back-simulation: nothing lost at the posts, more light in focus than real meta-atoms give,
/// and the report says what it is. N outside 2..=256 is refused.
#[test]
fn an_ideal_metasurface_is_simulated_beside_the_masks_and_loses_nothing_at_the_posts() {
    let dir = crate::util::tempdir();
    let d = dir.path();
    let recipe = quick_recipe(d, "[0.0]", "[0.532]");
    let r = recipe.to_str().unwrap();
    let o = crate::util::metafab(d, &["design", r, "--out", "o", "--quiet"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for args in [
        vec!["backsim", r, "--out", "o", "--quiet", "--synthetic-library"],
        vec![
            "backsim",
            r,
            "--out",
            "o",
            "--quiet",
            "--synthetic-library",
            "--ideal",
            "7",
        ],
    ] {
        let o = crate::util::metafab(d, &args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let read = |p: &str| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(d.join(p)).unwrap()).unwrap()
    };
    let (real, ideal) = (
        read("o/backsim/mtf.json"),
        read("o/backsim_ideal7/mtf.json"),
    );
    assert!(
        ideal["library"].as_str().unwrap().starts_with("ideal7"),
        "{}",
        ideal["library"]
    );
    assert!(ideal["warnings"][0]
        .as_str()
        .unwrap()
        .contains("ideal 7-level"));
    let (fr, fi) = (&real["fields"][0], &ideal["fields"][0]);
    assert!(
        fi["power"]["post_loss"].as_f64().unwrap().abs() < 1e-9,
        "{}",
        fi["power"]
    );
    assert!(fr["power"]["post_loss"].as_f64().unwrap() > 0.04);
    assert!(fi["efficiency"].as_f64().unwrap() > fr["efficiency"].as_f64().unwrap());
    // Both Strehls, each named: against the transmitted power, and against the aperture's
    // (their ratio is the transmitted share of the aperture power).
    for f in [fr, fi] {
        let b = &f["power"];
        let share = 1.0
            - b["substrate_cut"].as_f64().unwrap()
            - b["outside_region"].as_f64().unwrap()
            - b["post_loss"].as_f64().unwrap();
        let (s, sa) = (
            f["strehl_excl_post_loss"].as_f64().unwrap(),
            f["strehl_incl_post_loss"].as_f64().unwrap(),
        );
        assert!((sa / s - share).abs() < 1e-9, "{sa} / {s} vs {share}");
    }
    for n in ["1", "1000"] {
        let o = crate::util::metafab(
            d,
            &[
                "backsim",
                r,
                "--out",
                "o",
                "--quiet",
                "--synthetic-library",
                "--ideal",
                n,
            ],
        );
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains("ideal_levels"), "{err}");
    }
}

/// The sub-cell brute force (each cell m x m point samples at its sub-cells' midpoints, the
/// whole run on the p / m grid) converges to the cell model as 1 / m^2: the small lens at 30 deg
/// on an ideal 7-level metasurface (TE), m = 2, 3, 4. Compared: the efficiency over the share of
/// the aperture power that reaches the metasurface region (1 - substrate_cut - outside_region),
/// which takes out the one difference that is not the posts' model: the fine grid samples the
/// 40 um stop's hard edge finer, and the substrate band limit drops 0.2 % more of its power
/// (0.5 % in all: the tolerance is raised for this small stop). err(m) = that against the cell
/// model's: err(2) / err(4) within 4 +- 0.6 and err(3) / err(4) within 16/9 +- 0.3 (pure 1 / m^2
/// gives 4 and 1.78; measured 4.47 and 1.89: the brute force converges to the cell model less
/// 4e-4, its exact incident field against the cell model's plane-wave carrier), and Richardson
/// from m = 3, 4 within 1e-3 of the cell model while err(2) is 0.0126. Samples at the cells'
/// corners instead of the midpoints would converge as 1 / m (ratio 2). The point model is far
/// off. Deterministic: no randomness anywhere.
#[test]
fn the_subcell_brute_force_converges_to_the_cell_model_as_one_over_m_squared() {
    use metafab::backsim::engine::{simulate, Buffers, CaseResult};
    use metafab::backsim::metasurface::DesignPosts;
    use metafab::backsim::options::{CellModel, Polarisations};
    let lib = metafab::backsim::synthetic::ideal_library(
        7,
        &metafab::backsim::synthetic::synthetic_library(),
    );
    let run = |model: CellModel, m: Option<usize>| {
        let mut setup = small_setup(Polarisations::Te);
        setup.options.cell_model = model;
        setup.options.subcells = m;
        setup.options.substrate_cut_tolerance = 0.01;
        let sampling = setup.sampling().unwrap();
        assert_eq!(sampling.samples_per_cell, m.unwrap_or(1));
        let src = DesignPosts::new(setup.phase.clone(), setup.metasurface_radius_um, &lib);
        let mut buf = Buffers::new(sampling.n * sampling.samples_per_cell);
        let c = simulate(
            &setup,
            &sampling,
            &lib,
            &src,
            30.0,
            0.532,
            &mut FftPlanner::new(),
            &mut buf,
        )
        .unwrap();
        // The sub-cell PSF is read at the lattice pitch, on the same points as the others'.
        assert_eq!(c.psf.m, 2 * (8.0f64 / 0.22).floor() as usize + 1);
        assert!((c.psf.pitch_um - 0.22).abs() < 1e-12);
        c
    };
    let share =
        |c: &CaseResult| c.efficiency / (1.0 - c.budget.substrate_cut - c.budget.outside_region);
    let cell = run(CellModel::Cell, None);
    let point = run(CellModel::Point, None);
    let subs: Vec<CaseResult> = [2, 3, 4]
        .iter()
        .map(|&m| run(CellModel::Subcell, Some(m)))
        .collect();
    assert_eq!(subs[0].psf.cx_um, cell.psf.cx_um);
    let e: Vec<f64> = subs.iter().map(share).collect();
    let err: Vec<f64> = e.iter().map(|v| v - share(&cell)).collect();
    let r = (16.0 * e[2] - 9.0 * e[1]) / 7.0;
    eprintln!(
        "small lens 30 deg, efficiency / region share: point {:.6}, cell {:.6}, subcell m = 2, 3, 4: {e:?}; err {err:?}, ratios {:.3} {:.3}; Richardson(3, 4) {r:.6}",
        share(&point),
        share(&cell),
        err[0] / err[2],
        err[1] / err[2]
    );
    // The brute force sees more light in focus than the cell model (its sub-sample sum
    // exceeds the sinc it approximates), less the finer it is.
    assert!(err.iter().all(|&v| v > 0.0), "{err:?}");
    assert!(
        (err[0] / err[2] - 4.0).abs() < 0.6,
        "err(2)/err(4) = {}",
        err[0] / err[2]
    );
    assert!(
        (err[1] / err[2] - 16.0 / 9.0).abs() < 0.3,
        "err(3)/err(4) = {}",
        err[1] / err[2]
    );
    assert!(
        (r - share(&cell)).abs() < 1e-3 && err[0] > 0.01,
        "extrapolated {r} vs cell {}",
        share(&cell)
    );
    assert!(
        share(&point) - share(&cell) > 2.0 * err[0],
        "point {} cell {}",
        share(&point),
        share(&cell)
    );
    // The budget: the brute force has no cell orders of its own, its higher orders are
    // evanescent on its fine grid, and they tend to the cell model's count (exact sinc^2) as
    // 1 / m^2 (measured ratio 3.7); the parts sum as the cell model's do (to 0.97 here: the
    // +-8 um PSF window does not hold every aberrated ray of this fast little lens).
    let sum = |c: &CaseResult| {
        let b = c.budget;
        b.substrate_cut
            + b.outside_region
            + b.post_loss
            + b.sensor_cut
            + b.evanescent
            + b.cell_orders
            + b.psf_window
    };
    let orders = |c: &CaseResult| c.budget.evanescent + c.budget.cell_orders;
    let d: Vec<f64> = subs.iter().map(|c| orders(&cell) - orders(c)).collect();
    assert!(
        d.iter().all(|&v| v > 0.0) && (3.0..5.0).contains(&(d[0] / d[2])),
        "higher orders: cell {} vs {d:?}",
        orders(&cell)
    );
    for c in &subs {
        let b = c.budget;
        assert_eq!(b.cell_orders, 0.0);
        assert!(
            (sum(c) - sum(&cell)).abs() < 2e-3,
            "{} vs {}",
            sum(c),
            sum(&cell)
        );
        assert!(b.post_loss.abs() < 1e-9);
    }
}
