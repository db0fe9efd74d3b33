//! A point source at a finite object distance D: the aperture's spherical wave against the
//! plane wave and the exact path difference, the on-axis peak of an aberration-free lens
//! against the closed form sinc^2(k a^2 / (4 D)), `metafab backsim --object-distance-mm` and
//! its refusals, and the render's choice of bank for a flat scene.

use metafab::backsim::propagate::Grid;
use metafab::backsim::pupil::{aperture_field, incident};
use num_complex::Complex64;
use rustfft::FftPlanner;
use std::f64::consts::TAU;

const WL: f64 = 0.532;

fn wrap(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(TAU) - std::f64::consts::PI
}

/// At D = 1e9 um the spherical wave is the plane wave: the largest difference over the
/// clipped disc (radius 10 um) is the curvature's k a^2 / (2 D) = 5.9e-7 (under the 1e-6
/// asked), and the phase equals k (R - R0), computed independently, to 1e-9 rad.
#[test]
fn a_point_a_billion_um_away_is_the_plane_wave_and_its_phase_is_exact() {
    let g = Grid {
        n: 128,
        pitch_um: 0.22,
        cx_um: 0.0,
        cy_um: 0.0,
    };
    let a = 10.0;
    let k = TAU / WL;
    let nn = g.n * g.n;
    for deg in [0.0f64, 20.0, 60.0] {
        let s = deg.to_radians().sin();
        let mut plane = vec![Complex64::new(0.0, 0.0); nn];
        let mut sphere = plane.clone();
        let pp = aperture_field(&g, a, s, None, WL, &mut plane);
        let ps = aperture_field(&g, a, s, Some(1e9), WL, &mut sphere);
        let diff = plane
            .iter()
            .zip(&sphere)
            .map(|(p, q)| (p - q).norm())
            .fold(0.0, f64::max);
        let bound = k * a * a / (2.0 * 1e9);
        eprintln!("{deg} deg: max |plane - sphere| {diff:.3e} (curvature k a^2 / 2D {bound:.3e}), power {pp} vs {ps}");
        assert!(diff < 1e-6, "{deg} deg: {diff}");
        assert!(diff <= 1.05 * bound, "{deg} deg: {diff} vs {bound}");
        assert!((pp / ps - 1.0).abs() < 1e-9);
    }
    let points = [
        (0.0, 0.0),
        (9.0, 0.0),
        (-9.0, 3.0),
        (4.0, -8.5),
        (-6.0, -6.0),
    ];
    for deg in [0.0f64, 30.0, 70.0] {
        let s = deg.to_radians().sin();
        let t = s / (1.0 - s * s).sqrt();
        for d in [2e4, 1e9] {
            let xs = -d * t;
            let r0 = xs.hypot(d);
            for &(x, y) in &points {
                let r = (x - xs).hypot(y).hypot(d);
                // Independently: the naive difference where it is accurate (D = 20 mm: 5e-12
                // um of rounding), else R0 (sqrt(1 + u) - 1) through expm1 and ln_1p.
                let path = if d < 1e5 {
                    r - r0
                } else {
                    let u = (x * x + y * y - 2.0 * x * xs) / (r0 * r0);
                    r0 * (0.5 * u.ln_1p()).exp_m1()
                };
                let v = incident(x, y, s, Some(d), WL);
                let err = wrap(v.arg() - wrap(k * path)).abs();
                assert!(
                    err < 1e-9,
                    "{deg} deg, D {d}, ({x}, {y}): phase error {err:.2e}"
                );
                assert!((v.norm() - r0 / r).abs() < 1e-14);
            }
        }
    }
}

/// An aberration-free lens with its stop at the aperture: a 40 um stop on 100 um of fused
/// silica, the exact focusing phase -k (sqrt(r^2 + f^2) - f) (its binomial series to r^16,
/// truncation < 1e-6 rad) on 64 ideal unit-amplitude levels, focusing through f = 120 um of air
/// onto the pixels (no cover glass, so the hyperboloid is exact).
fn perfect_setup(d_um: Option<f64>) -> metafab::backsim::engine::Setup {
    use metafab::material::Material;
    let f = 120.0;
    let r0 = 40.0;
    let k = TAU / WL;
    // sqrt(1 + v) - 1 = sum_n binom(1/2, n) v^n, v = r^2 / f^2 = u r0^2 / f^2.
    let mut coefficients_rad = Vec::new();
    let mut binom = 1.0;
    for n in 1..=8 {
        binom *= (0.5 - (n - 1) as f64) / n as f64;
        coefficients_rad.push(-k * f * binom * (r0 * r0 / (f * f)).powi(n));
    }
    metafab::backsim::engine::Setup {
        aperture_radius_um: 20.0,
        substrate_um: 100.0,
        substrate: Material::fused_silica(),
        air_gap_um: f,
        cover_um: 0.0,
        cover: Material::fused_silica(),
        cover_to_pixels_um: 0.0,
        metasurface_radius_um: r0,
        phase: metafab::design::EvenPhase {
            norm_radius_um: r0,
            coefficients_rad,
        },
        pitch_um: 0.22,
        options: metafab::backsim::BacksimOptions {
            fields_deg: vec![0.0],
            wavelengths_um: vec![WL],
            psf_half_width_um: 8.0,
            polarisations: metafab::backsim::options::Polarisations::Te,
            object_distance_um: d_um,
            ..Default::default()
        },
    }
}

fn simulate_perfect(d_um: Option<f64>) -> metafab::backsim::engine::CaseResult {
    use metafab::backsim::engine::{simulate, Buffers};
    use metafab::backsim::metasurface::DesignPosts;
    let lib = metafab::backsim::synthetic::ideal_library(
        64,
        &metafab::backsim::synthetic::synthetic_library(),
    );
    let setup = perfect_setup(d_um);
    let sampling = setup.sampling().unwrap();
    let src = DesignPosts::new(setup.phase.clone(), setup.metasurface_radius_um, &lib);
    let mut buf = Buffers::new(sampling.n);
    simulate(
        &setup,
        &sampling,
        &lib,
        &src,
        0.0,
        WL,
        &mut FftPlanner::new(),
        &mut buf,
    )
    .unwrap()
}

/// On axis, a point at D costs an aberration-free lens (stop = the aperture, radius a) the
/// on-axis intensity sinc^2(k a^2 / (4 D)) at the infinity focus: the back-simulated PSF peak
/// at D over the peak of the plane wave, at two distances (ratios 0.80 and 0.55).
///
/// Tolerance 1e-3 on the ratio. Measured: -1.3e-4 and -3.9e-4. Of that, the paraxial closed
/// form itself accounts for -5.7e-5 and -4.8e-5 (the exact |int (R0/R) exp(i k (R - R0)) dA|^2
/// / (pi a^2)^2, by a 2e5-point radial sum, against sinc^2). The rest comes from the lens, not
/// from the distance model: the focus field sent back to the aperture is a plane wave only up
/// to the diffraction ripples of the metasurface's rim and the band-limited windows, and with
/// the metasurface radius 60 um instead of 40 um the residual changes sign (+3.1e-4,
/// +1.4e-4). 1e-3 is 2.5 times the largest measured; a wrong factor in the curvature (k a^2 /
/// (2 D) instead of / (4 D)) moves the ratios by more than 0.25.
const TOL: f64 = 1e-3;

#[test]
fn the_peak_of_a_perfect_lens_falls_as_the_closed_form_defocus_sinc_squared() {
    let a: f64 = 20.0;
    let k = TAU / WL;
    let inf = simulate_perfect(None);
    eprintln!(
        "infinity: Strehl {:.4} (64 levels: sinc^2(1/64) = 0.9992), peak {:.6}",
        inf.strehl_excl_post_loss, inf.peak
    );
    assert!(inf.strehl_excl_post_loss > 0.99, "the lens is not perfect");
    let c = inf.psf.m / 2;
    for x in [0.8f64, 1.3] {
        let d = k * a * a / (4.0 * x);
        let fin = simulate_perfect(Some(d));
        let want = (x.sin() / x).powi(2);
        let got = fin.peak / inf.peak;
        let centre = fin.psf.intensity[c * fin.psf.m + c] / inf.psf.intensity[c * inf.psf.m + c];
        eprintln!(
            "D = {d:.1} um: peak ratio {got:.5}, centre-sample ratio {centre:.5}, sinc^2({x}) = {want:.5}, difference {:.2e}",
            got - want
        );
        assert!((got - want).abs() < TOL, "D {d}: {got} vs {want}");
    }
}

/// `metafab backsim --object-distance-mm 20` writes `backsim_d20mm/` (and nothing at
/// `backsim/`) whose `mtf.json` records the distance; 0, -3, NaN and inf are one-line errors
/// that write nothing.
#[test]
fn backsim_at_a_finite_distance_writes_its_own_folder_and_refuses_bad_distances() {
    let dir = crate::util::tempdir();
    let d = dir.path();
    let recipe = crate::backsim::quick_recipe(d, "[0.0]", "[0.532]");
    let r = recipe.to_str().unwrap();
    let o = crate::util::metafab(d, &["design", r, "--out", "o", "--quiet"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let before = crate::util::files_under(&d.join("o"));
    for bad in ["0", "-3", "NaN", "inf"] {
        let o = crate::util::metafab(
            d,
            &[
                "backsim",
                r,
                "--out",
                "o",
                "--quiet",
                "--synthetic-library",
                "--object-distance-mm",
                bad,
            ],
        );
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{bad}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        assert!(
            err.contains("--object-distance-mm") && err.contains("allowed"),
            "{err}"
        );
        assert_eq!(crate::util::files_under(&d.join("o")), before, "{bad}");
    }
    let o = crate::util::metafab(
        d,
        &[
            "backsim",
            r,
            "--out",
            "o",
            "--quiet",
            "--synthetic-library",
            "--object-distance-mm",
            "20",
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("backsim_d20mm/mtf.json"));
    assert!(!d.join("o/backsim").exists());
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("o/backsim_d20mm/mtf.json")).unwrap())
            .unwrap();
    assert_eq!(
        v["object_distance_mm"].as_f64(),
        Some(20.0),
        "{}",
        v["object_distance_mm"]
    );
    assert!(d.join("o/backsim_d20mm/psf/psf_0p0deg_532nm.npy").is_file());
}

/// The render picks the bank for a flat scene's distance: at 1000 mm infinity stands in (the
/// criterion's numbers in the warnings), at 20 mm the bank at 20 mm is back-simulated in
/// process and used; a bank whose recorded distance is not the scene's is refused.
#[test]
fn the_render_uses_the_bank_for_the_scenes_distance() {
    let dir = crate::util::tempdir();
    let d = dir.path();
    let recipe = crate::backsim::quick_recipe(d, "[0.0, 10.0]", "[0.532]");
    let r = recipe.to_str().unwrap();
    for args in [
        vec!["design", r, "--out", "o", "--quiet"],
        vec!["backsim", r, "--out", "o", "--quiet", "--synthetic-library"],
    ] {
        let o = crate::util::metafab(d, &args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    // The scene 2 mm wide at 20 mm (2.9 deg half-width), 100 mm wide at 1000 mm (2.9 deg);
    // 2 mm at 1000 mm would image within one pixel, which the render refuses (below).
    let render = |mm: &str| {
        let size = if mm == "1000" { "100" } else { "2" };
        crate::util::metafab(
            d,
            &[
                "render",
                r,
                "--out",
                "o",
                "--quiet",
                "--synthetic-library",
                "--scene",
                "builtin:bars",
                "--scene-pixels",
                "64",
                "--size-mm",
                size,
                "--distance-mm",
                mm,
                "--no-noise",
            ],
        )
    };
    let report = || -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(d.join("o/render/bars/render.json")).unwrap())
            .unwrap()
    };
    let o = render("1000");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v = report();
    assert_eq!(v["bank"], "backsim");
    assert!(v["object_distance_mm"].is_null());
    let w = v["warnings"].to_string();
    assert!(w.contains("stands in") && w.contains("sinc^2"), "{w}");
    assert!(!d.join("o/backsim_d1000mm").exists());
    let o = render("20");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v = report();
    assert_eq!(v["bank"], "backsim_d20mm");
    assert_eq!(v["object_distance_mm"].as_f64(), Some(20.0));
    // A bank that says it is for another distance is refused, naming its folder.
    let p = d.join("o/backsim_d20mm/mtf.json");
    let text = std::fs::read_to_string(&p).unwrap();
    let text = text.replace(
        "\"object_distance_mm\": 20.0",
        "\"object_distance_mm\": 30.0",
    );
    assert!(text.contains("30.0"));
    std::fs::write(&p, text).unwrap();
    let o = render("20");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(
        err.contains("backsim_d20mm") && err.contains("object_distance_mm"),
        "{err}"
    );
}
