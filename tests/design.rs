//! Lens design: the tracer against exact answers (Snell through a slab, a hyperbolic lens's
//! perfect focus, a quadratic lens's chief ray in closed form), the optimiser's return to a
//! known optimum and its independence of the seed, the NA target held through the air gap, the
//! Airy radius of the traced NA, and `metafab design` end to end.

use crate::util::*;
use metafab::design::merit::spot;
use metafab::design::optimise::{optimise, optimise_from, params, Seed};
use metafab::design::profile::{HyperbolicPhase, QuadraticPhase};
use metafab::design::pupil::{rim, rings, square_grid, PupilDensity};
use metafab::design::system::LensSystem;
use metafab::design::trace::{field_direction, trace, Lost};
use metafab::design::EvenPhase;
use metafab::progress::Progress;
use nalgebra::{Vector2, Vector3};

fn reference() -> (metafab::recipe::LoadedRecipe, LensSystem) {
    let r = metafab::recipe::load(default_recipe()).unwrap();
    let s = LensSystem::from_recipe(&r.recipe.system).unwrap();
    (r, s)
}

fn flat() -> EvenPhase {
    EvenPhase {
        norm_radius_um: 770.0,
        coefficients_rad: vec![0.0; 3],
    }
}

#[test]
fn skew_rays_through_bare_slabs_obey_snell() {
    let (_, sys) = reference();
    let n = sys.n_substrate;
    for (th_deg, az_deg) in [(0.0, 0.0), (10.0, 0.0), (40.0, 30.0), (70.0, 125.0)] {
        let (th, az): (f64, f64) = (f64::to_radians(th_deg), f64::to_radians(az_deg));
        let dir = Vector3::new(th.sin() * az.cos(), th.sin() * az.sin(), th.cos());
        let stop = Vector2::new(31.0, -47.0);
        let p = trace(&sys, &flat(), dir, stop).unwrap();
        // Snell: sin(theta_air) = n sin(theta_substrate).
        assert!(
            (n * p.incidence_rad.sin() - th.sin()).abs() < 1e-12,
            "{th_deg}"
        );
        // The ray stays in its plane of incidence: the lateral shift is along (cos az, sin az)
        // with length t tan(theta_s) in the substrate.
        let ths = (th.sin() / n).asin();
        let shift = p.metasurface - stop;
        let expect = Vector2::new(az.cos(), az.sin()) * (sys.substrate_um * ths.tan());
        assert!(
            (shift - expect).norm() < 1e-9,
            "{th_deg}: {shift} vs {expect}"
        );
        // Through the air gap, the cover glass and the last gap the ray leaves parallel to how
        // it came in; the closed-form landing point.
        let thc = (th.sin() / sys.n_cover).asin();
        let air = sys.air_gap_um + sys.cover_to_pixels_um;
        let total = sys.substrate_um * ths.tan() + air * th.tan() + sys.cover_um * thc.tan();
        let expect = stop + Vector2::new(az.cos(), az.sin()) * total;
        assert!((p.image - expect).norm() < 1e-9, "{th_deg}");
    }
}

#[test]
fn hyperbolic_lens_focuses_an_axial_bundle_perfectly() {
    let (_, sys) = reference();
    let f = 580.0;
    // No cover glass: air from the metasurface to the pixels, at the focal distance.
    let sys = LensSystem {
        cover_um: 0.0,
        cover_to_pixels_um: 20.0,
        air_gap_um: f - 20.0,
        ..sys
    };
    let h = HyperbolicPhase {
        focal_um: f,
        wavelength_um: sys.wavelength_um,
    };
    let pupil = rings(
        sys.stop_radius_um,
        PupilDensity {
            rings: 16,
            spokes: 48,
        },
    );
    let s = spot(&sys, &h, 0.0, &pupil);
    assert!(s.lost.is_empty());
    assert!(s.rms_um < 1e-6, "{}", s.rms_um);
    assert!(s.centroid.norm() < 1e-9);
}

#[test]
fn quadratic_lens_chief_ray_matches_closed_form() {
    let (_, sys) = reference();
    let q = QuadraticPhase {
        focal_um: 560.0,
        wavelength_um: sys.wavelength_um,
    };
    for th_deg in [5.0f64, 20.0, 45.0, 70.0] {
        let th = th_deg.to_radians();
        let p = trace(&sys, &q, field_direction(th_deg), Vector2::zeros()).unwrap();
        // Chief ray: through the stop centre, across the substrate, deflected by -r/f.
        let xm = sys.substrate_um * (th.sin() / sys.n_substrate).asin().tan();
        let s_out = th.sin() - xm / q.focal_um;
        let x = xm
            + (sys.air_gap_um + sys.cover_to_pixels_um) * s_out.asin().tan()
            + sys.cover_um * (s_out / sys.n_cover).asin().tan();
        assert!((p.metasurface.x - xm).abs() < 1e-9);
        assert!(
            (p.image.x - x).abs() < 1e-9,
            "{th_deg}: {} vs {x}",
            p.image.x
        );
        assert!(p.image.y.abs() < 1e-12);
    }
    // The same profile as a one-term EvenPhase traces identically.
    let e = q.to_even(770.0);
    let a = trace(&sys, &q, field_direction(33.0), Vector2::new(20.0, 50.0)).unwrap();
    let b = trace(&sys, &e, field_direction(33.0), Vector2::new(20.0, 50.0)).unwrap();
    assert!((a.image - b.image).norm() < 1e-9);
}

#[test]
fn evanescent_and_vignetted_rays_are_flagged() {
    let (_, sys) = reference();
    // A lens of focal length 100 um deflects the rim of a 70-degree bundle past grazing.
    let q = QuadraticPhase {
        focal_um: 100.0,
        wavelength_um: sys.wavelength_um,
    };
    let r = trace(&sys, &q, field_direction(70.0), Vector2::new(100.0, 0.0));
    assert_eq!(r, Err(Lost::EvanescentPhase));
    let r = trace(
        &sys,
        &flat(),
        field_direction(0.0),
        Vector2::new(200.0, 0.0),
    );
    assert_eq!(r, Err(Lost::Stop));
    let small = LensSystem {
        metasurface_radius_um: 300.0,
        ..sys
    };
    let r = trace(&small, &flat(), field_direction(70.0), Vector2::zeros());
    assert_eq!(r, Err(Lost::Metasurface));
}

#[test]
fn optimiser_returns_to_a_known_optimum_and_ignores_the_seed() {
    let (rec, sys) = reference();
    let opts = &rec.recipe.design;
    let fields = opts.optimisation_fields(rec.recipe.system.optics.half_fov_deg);
    let p = params(&sys, opts, true, Some(rec.recipe.system.optics.na_eff));
    let hidden = Progress::hidden();
    let a = optimise(&sys, &p, Seed::Quadratic, &fields, opts, &hidden).unwrap();
    let b = optimise(&sys, &p, Seed::Hyperbolic, &fields, opts, &hidden).unwrap();
    assert!(a.lm.converged && b.lm.converged);
    assert!((a.lm.merit - b.lm.merit).abs() < 1e-8 * a.lm.merit);
    assert!((a.air_gap_um - b.air_gap_um).abs() < 1e-3);
    // Perturb the optimum (1 % in every coefficient, 10 um in the gap) and restart.
    let mut pert = a.phase.clone();
    for (i, c) in pert.coefficients_rad.iter_mut().enumerate() {
        *c *= 1.0 + 0.01 * if i % 2 == 0 { 1.0 } else { -1.0 };
    }
    let c = optimise_from(
        &sys,
        &p,
        (&pert, a.air_gap_um + 10.0),
        &fields,
        opts,
        &hidden,
    )
    .unwrap();
    assert!((c.lm.merit - a.lm.merit).abs() < 1e-8 * a.lm.merit);
    assert!((c.air_gap_um - a.air_gap_um).abs() < 1e-3);
    // The phase itself (not only the merit) is the same: compare the deflection profile.
    for r in [100.0, 300.0, 500.0, 700.0] {
        let (da, dc) = (a.phase.dphase_dr(r), c.phase.dphase_dr(r));
        assert!((da - dc).abs() < 1e-5 * da.abs(), "r={r}: {da} vs {dc}");
    }
}

#[test]
fn design_cli_writes_a_report_under_the_airy_radius() {
    let dir = tempdir();
    let out = dir.path().join("d");
    let o = metafab(
        dir.path(),
        &[
            "design",
            default_recipe().to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--quiet",
            "--json",
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let printed: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let text = std::fs::read_to_string(out.join("design.json")).unwrap();
    let j: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(printed, j);
    let airy = j["airy_radius_um"].as_f64().unwrap();
    assert_eq!(j["wavelength_um"].as_f64(), Some(0.532));
    assert_eq!(j["na_target"].as_f64(), Some(0.167));
    assert_eq!(j["na_target_held"].as_bool(), Some(true));
    // The optimised air gap plus the recipe's 100 um cover glass and 20 um to the pixels.
    let gap = j["air_gap_um"].as_f64().unwrap();
    assert!((300.0..700.0).contains(&gap), "air gap {gap}");
    assert!((j["sensor_distance_um"].as_f64().unwrap() - (gap + 120.0)).abs() < 1e-9);
    let phase: EvenPhase = serde_json::from_value(j["phase"].clone()).unwrap();
    let (_, sys) = reference();
    let sys = sys.with_air_gap(gap);
    // The traced NA is the lens's, held at the recipe's 0.167: the on-axis ray through the
    // stop's edge traced here from the file's phase and gap.
    let na = j["na_traced"].as_f64().unwrap();
    let marginal = trace(
        &sys,
        &phase,
        field_direction(0.0),
        Vector2::new(sys.stop_radius_um, 0.0),
    )
    .unwrap();
    assert!((marginal.image_direction.norm() - na).abs() < 1e-12, "{na}");
    assert!((na - 0.167).abs() < 0.002, "traced NA {na}");
    // It agrees within 0.003 with the back-simulation's geometric pupil of a perfect focus on
    // axis through this sensor stack (the stop's disc on the metasurface to the axis on the
    // pixels), computed here for this design (the committed MTF baseline holds the pupil of
    // the design before the NA was held, 0.1903, until it is regenerated).
    use metafab::backsim::propagate::Layer;
    let layers = [
        Layer {
            thickness_um: gap,
            index: 1.0,
        },
        Layer {
            thickness_um: sys.cover_um,
            index: sys.n_cover,
        },
        Layer {
            thickness_um: sys.cover_to_pixels_um,
            index: 1.0,
        },
    ];
    let na_bs =
        metafab::backsim::mtf::effective_pupil(&layers, 0.0, sys.stop_radius_um, 0.0).na_tangential;
    assert!(
        (na - na_bs).abs() < 0.003,
        "traced NA {na} vs backsim's pupil {na_bs}"
    );
    // Airy radius 0.61 lambda / NA at the traced NA (here the target's 1.943 um, BRIEF).
    assert!((airy - 0.61 * 0.532 / na).abs() < 1e-12, "{airy}");
    assert!((airy - 1.943).abs() < 0.025, "{airy}");
    let fields = j["fields"].as_array().unwrap();
    assert_eq!(fields.len(), 9);
    // RMS spots against an independent brute-force pupil: a 200 x 200 square grid over the
    // stop (31,000 equal-weight rays) instead of the Gauss-Legendre rings (agreement 2 %, the
    // square grid's own edge error); the chief ray's hit and the image height likewise.
    let dense = square_grid(sys.stop_radius_um, 200);
    let mut worst: f64 = 0.0;
    for f in fields {
        let angle = f["angle_deg"].as_f64().unwrap();
        let rms = f["rms_spot_um"].as_f64().unwrap();
        // The seed's criterion: inside the Airy radius. (Not within Airy/3 at NA 0.167: the
        // worst, about 1.05 um at 40 deg, is what a flat sensor leaves with one phase surface.)
        assert!(rms < airy, "{f}");
        assert!(f["airy_radius_um"].as_f64() == Some(airy), "{f}");
        worst = worst.max(rms);
        let brute = spot(&sys, &phase, angle, &dense);
        assert!(brute.lost.is_empty(), "{angle} deg: lost rays");
        assert!(
            (rms - brute.rms_um).abs() < 0.02 * brute.rms_um,
            "{angle} deg: RMS {rms} vs brute-force pupil {}",
            brute.rms_um
        );
        let h = f["image_height_um"].as_f64().unwrap();
        assert!(
            (h - brute.centroid.x.abs()).abs() < 0.01,
            "{angle} deg: {h} vs {}",
            brute.centroid.x
        );
        let chief = trace(&sys, &phase, field_direction(angle), Vector2::zeros()).unwrap();
        assert!((f["chief_ray_hit_um"].as_f64().unwrap() - chief.metasurface.x).abs() < 1e-9);
        // The chief ray's hit in closed form: through the substrate at sin(theta) / n.
        let sg = angle.to_radians().sin() / sys.n_substrate;
        let x = sys.substrate_um * sg / (1.0 - sg * sg).sqrt();
        assert!((chief.metasurface.x - x).abs() < 1e-9, "{angle} deg");
        let inc = f["mean_incidence_deg"].as_f64().unwrap();
        assert!(
            (inc - sg.asin().to_degrees()).abs() < 1.0,
            "{angle} deg: mean incidence {inc}"
        );
        assert!(f["footprint"]["y_half_width_um"].as_f64().unwrap() > 0.9 * sys.stop_radius_um);
    }
    // The worst spot of the optimum at NA 0.167 (1.052 um when the NA target came in): a
    // worse optimiser fails here.
    assert!(worst < 1.07, "worst RMS {worst}");
    // Image height at 70 deg: about 540 um with the sensor about 570 um behind the metasurface
    // (BRIEF's quick trace); with the NA held at 0.167 the sensor is about 683 um behind it
    // and the image about 624 um high.
    let h70 = fields[8]["image_height_um"].as_f64().unwrap();
    assert!((h70 - 624.0).abs() < 10.0, "{h70}");
    // Largest local deflection over the radii rays cross, from rim rays of every degree of
    // field traced here: (lambda / 2 pi) |dphi/dr| on [0, r_max].
    let mut r_max: f64 = 0.0;
    for a in 0..=70 {
        for p in rim(sys.stop_radius_um, 720) {
            if let Ok(r) = trace(&sys, &phase, field_direction(a as f64), p) {
                r_max = r_max.max(r.metasurface.norm());
            }
        }
    }
    let defl = (0..=20000)
        .map(|k| 0.532 / std::f64::consts::TAU * phase.dphase_dr(r_max * k as f64 / 20000.0).abs())
        .fold(0.0, f64::max);
    let reported = j["max_local_deflection"].as_f64().unwrap();
    assert!(
        (reported - defl).abs() < 1e-3 * defl,
        "{reported} vs {defl} (r_max {r_max})"
    );
    assert!(j.get("aliased_radius_um").is_some());
    assert_eq!(phase.coefficients_rad.len(), 5);
    assert!(!j["local_incidence"]["rows"].as_array().unwrap().is_empty());
    for p in [
        "spot_diagrams",
        "rms_spot",
        "image_height",
        "phase_profile",
        "local_deflection",
    ] {
        for ext in ["png", "svg"] {
            assert!(out.join(format!("{p}.{ext}")).is_file(), "{p}.{ext}");
        }
    }
    // Same inputs, same bytes.
    let out2 = dir.path().join("e");
    let o = metafab(
        dir.path(),
        &[
            "design",
            default_recipe().to_str().unwrap(),
            "--out",
            out2.to_str().unwrap(),
            "--quiet",
        ],
    );
    assert!(o.status.success());
    assert_eq!(
        text,
        std::fs::read_to_string(out2.join("design.json")).unwrap()
    );
}

#[test]
fn bad_design_options_are_one_line_errors() {
    let dir = tempdir();
    let text = recipe_with(
        "phase_terms = 5",
        "phase_terms = 5\npupil = { rings = 0, spokes = 8 }",
    );
    let p = write(dir.path(), "bad.toml", &text);
    let o = metafab(
        dir.path(),
        &["design", p.to_str().unwrap(), "--out", "x", "--quiet"],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains("design.pupil.rings"), "{err}");
    assert!(!dir.path().join("x").exists());
}

#[test]
fn a_metasurface_too_small_for_the_field_is_a_one_line_error() {
    let dir = tempdir();
    let text = recipe_with("diameter_um = 1540.0", "diameter_um = 1200.0");
    let p = write(dir.path(), "small.toml", &text);
    let o = metafab(
        dir.path(),
        &["design", p.to_str().unwrap(), "--out", "x", "--quiet"],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains("outside the metasurface"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(!dir.path().join("x").exists());
}

#[test]
fn a_fixed_air_gap_stays_fixed() {
    let dir = tempdir();
    let text = recipe_with("optimise_air_gap = true", "optimise_air_gap = false");
    let p = write(dir.path(), "fixed.toml", &text);
    let rec = metafab::recipe::load(&p).unwrap();
    let out = dir.path().join("d");
    let rep = metafab::design::run(
        &rec.recipe.system,
        &rec.recipe.design,
        &rec.origin(),
        &out,
        &Progress::hidden(),
    )
    .unwrap();
    assert_eq!(rep.air_gap_um, 450.0);
    assert!((rep.sensor_distance_um - 570.0).abs() < 1e-12);
    assert!(!rep.air_gap_optimised);
    for f in &rep.fields {
        assert!(f.rms_spot_um < f.airy_radius_um, "{f:?}");
    }
}

/// A fast variant of the default recipe (3 phase terms, fields every 10 deg, a 4 x 12 pupil,
/// no sampling penalty), with `na_eff` and `optimise_air_gap` set.
fn fast_recipe(dir: &std::path::Path, na: f64, gap_free: bool) -> metafab::recipe::LoadedRecipe {
    let text = recipe_with("na_eff = 0.167", &format!("na_eff = {na}"))
        .replacen(
            "optimise_air_gap = true",
            &format!("optimise_air_gap = {gap_free}"),
            1,
        )
        .replacen(
            "phase_terms = 5",
            "phase_terms = 3\noptimise_field_step_deg = 10.0\n\
             pupil = { rings = 4, spokes = 12 }\nsampling_penalty = { weight_um2 = 0.0 }",
            1,
        );
    let p = write(dir, &format!("fast_{na}_{gap_free}.toml"), &text);
    metafab::recipe::load(&p).unwrap()
}

/// n sin u at the pixels of the on-axis ray through the stop's edge, traced here.
fn marginal_na(sys: &LensSystem, phase: &EvenPhase) -> f64 {
    trace(
        sys,
        phase,
        field_direction(0.0),
        Vector2::new(sys.stop_radius_um, 0.0),
    )
    .unwrap()
    .image_direction
    .norm()
}

#[test]
fn the_optimiser_holds_the_na_target_through_the_air_gap() {
    let dir = tempdir();
    let hidden = Progress::hidden();
    let mut gaps = Vec::new();
    for target in [0.15, 0.18] {
        let rec = fast_recipe(dir.path(), target, true);
        let (s, o) = (&rec.recipe.system, &rec.recipe.design);
        let (rep, _) = metafab::design::design(s, o, &rec.origin(), &hidden).unwrap();
        assert!(rep.merit.converged, "{target}");
        assert_eq!(rep.na_target, target);
        assert!(rep.na_target_held);
        let sys = LensSystem::from_recipe(s)
            .unwrap()
            .with_air_gap(rep.air_gap_um);
        let na = marginal_na(&sys, &rep.phase);
        assert!((na - target).abs() < 0.002, "target {target}: traced {na}");
        assert!((na - target).abs() < 1e-9, "held exactly: {target} vs {na}");
        assert!((rep.na_traced - na).abs() < 1e-12);
        // Still a focused lens: the gap followed the focus of that NA.
        for f in &rep.fields {
            assert!(f.rms_spot_um < rep.airy_radius_um, "{target}: {f:?}");
        }
        // Without the target the same problem settles on another NA: the target does the work.
        let fields = o.optimisation_fields(s.optics.half_fov_deg);
        let sys0 = LensSystem::from_recipe(s).unwrap();
        let free = optimise(
            &sys0,
            &params(&sys0, o, true, None),
            o.seed,
            &fields,
            o,
            &hidden,
        )
        .unwrap();
        let na_free = marginal_na(&sys0.with_air_gap(free.air_gap_um), &free.phase);
        assert!(
            (na_free - target).abs() > 0.005,
            "unconstrained NA {na_free} vs target {target}"
        );
        gaps.push(rep.air_gap_um);
    }
    // The smaller NA focuses further away (f about r_s / NA: 733 vs 611 um).
    assert!(gaps[0] > gaps[1] + 80.0, "{gaps:?}");
}

#[test]
fn spots_are_judged_against_the_airy_radius_of_the_traced_na() {
    // With the air gap fixed the target cannot be held without defocus: the focus sets the NA,
    // which is reported beside the target, and the Airy radius is the traced NA's.
    let dir = tempdir();
    let rec = fast_recipe(dir.path(), 0.167, false);
    let (s, o) = (&rec.recipe.system, &rec.recipe.design);
    let mut opts = o.clone();
    opts.sampling_penalty = Default::default();
    let (rep, _) = metafab::design::design(s, &opts, &rec.origin(), &Progress::hidden()).unwrap();
    assert!(!rep.na_target_held);
    assert_eq!(rep.na_target, 0.167);
    assert_eq!(rep.air_gap_um, s.sensor.air_gap_um);
    let sys = LensSystem::from_recipe(s)
        .unwrap()
        .with_air_gap(rep.air_gap_um);
    let na = marginal_na(&sys, &rep.phase);
    assert!((rep.na_traced - na).abs() < 1e-12);
    assert!((na - 0.167).abs() > 0.01, "traced {na}");
    let airy = 0.61 * s.optics.wavelength_um / na;
    assert!(
        (rep.airy_radius_um - airy).abs() < 1e-12 * airy,
        "{}",
        rep.airy_radius_um
    );
    assert!((rep.airy_radius_um - s.airy_radius_um()).abs() > 0.1);
    for f in &rep.fields {
        assert_eq!(f.airy_radius_um, rep.airy_radius_um);
    }
    assert!(rep
        .definitions
        .airy_radius
        .starts_with("0.61 lambda / na_traced"));
    // The sampling penalty's budget (Airy/3) is of the traced NA too: of the penalised design
    // it judges (here rejected, so made again as the stage makes it: spots only, then from
    // there with the penalty), not of the recipe's NA.
    let hidden = Progress::hidden();
    let sys0 = LensSystem::from_recipe(s).unwrap();
    let p = params(&sys0, &opts, false, None);
    let fields = opts.optimisation_fields(s.optics.half_fov_deg);
    let mut plain = opts.clone();
    plain.sampling_penalty.weight_um2 = 0.0;
    let o0 = optimise(&sys0, &p, opts.seed, &fields, &plain, &hidden).unwrap();
    let o1 = optimise_from(
        &sys0,
        &p,
        (&o0.phase, o0.air_gap_um),
        &fields,
        &opts,
        &hidden,
    )
    .unwrap();
    let na1 = marginal_na(&sys0.with_air_gap(o1.air_gap_um), &o1.phase);
    let third = opts.sampling_penalty.rms_budget_airy;
    let budget = third * 0.61 * s.optics.wavelength_um / na1;
    let note = &rep.merit.sampling_penalty_outcome.note;
    assert!(note.contains(&format!("budget {budget:.4} um")), "{note}");
    let recipe_budget = third * s.airy_radius_um();
    assert!(!note.contains(&format!("{recipe_budget:.4}")), "{note}");
}

#[test]
fn sampling_check_and_incidence_table_are_exact_for_a_quadratic_phase() {
    use metafab::design::analysis::{footprint, footprint_rays, local_incidence, sampling};
    let (_, sys) = reference();
    // D(r) = r / f exactly: the limit lambda / (2p) is crossed at r = f lambda / (2p).
    let f = 500.0;
    let e = QuadraticPhase {
        focal_um: f,
        wavelength_um: sys.wavelength_um,
    }
    .to_even(770.0);
    let rays70 = footprint_rays(&sys, &e, 70.0);
    let fp0 = footprint(&footprint_rays(&sys, &e, 0.0)).unwrap();
    let fp70 = footprint(&rays70).unwrap();
    let s = sampling(&e, sys.wavelength_um, 0.22, &[fp0, fp70]);
    let limit = sys.wavelength_um / 0.44;
    assert!((s.deflection_limit - limit).abs() < 1e-15);
    assert!((s.aliased_radius_um.unwrap() - f * limit).abs() < 1e-9);
    assert!((s.max_local_deflection - fp70.r_max_um / f).abs() < 1e-12);
    assert_eq!(s.ray_radii_um.len(), 2, "two separate radius intervals");
    // A lens that never exceeds the limit where rays pass: no aliased radius.
    let s = sampling(&e, sys.wavelength_um, 0.22, &[fp0]);
    assert_eq!(s.aliased_radius_um, None);
    // One field: every bin it crosses has max = mean = its substrate angle.
    let ths = (70f64.to_radians().sin() / sys.n_substrate)
        .asin()
        .to_degrees();
    let rows = local_incidence(&[rays70], 770.0, 5.0);
    let hit: Vec<_> = rows.iter().filter(|r| r.rays > 0).collect();
    assert!(!hit.is_empty());
    for r in hit {
        assert!((r.max_deg.unwrap() - ths).abs() < 1e-9);
        assert!((r.mean_deg.unwrap() - ths).abs() < 1e-9);
    }
}
