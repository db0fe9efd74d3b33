//! Fabrication tolerance (`metafab::tolerance`): the zero error model gives exactly the
//! nominal back-simulation, the Monte Carlo is reproducible from its seed (and a run of N is
//! the first N of a longer one), a bias of the library's step turns each post into its
//! neighbour (RCWA), the yield's interval against its closed form, and the windows' sizes.

use crate::layout::{design_json, run_layout, small_recipe, test_pdk};
use crate::util::*;
use metafab::progress::Progress;
use metafab::tolerance::model::ErrorModel;
use metafab::tolerance::options::ToleranceOptions;
use metafab::tolerance::{self, RunOptions};
use std::path::Path;

/// The small lens laid out with the test PDK in `d/o`; (recipe, PDK).
fn small_lens(d: &Path) -> (metafab::recipe::LoadedRecipe, metafab::pdk::Pdk) {
    test_pdk(d);
    design_json(&d.join("o"), 30.0, true);
    let recipe = small_recipe(d, &[]);
    run_layout(d, &recipe, &d.join("o"), &[]);
    // The back-simulation needs the design's air gap (the design stage writes it).
    let p = d.join("o/design.json");
    let mut j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
    j["air_gap_um"] = serde_json::json!(50.0);
    std::fs::write(&p, serde_json::to_string_pretty(&j).unwrap()).unwrap();
    let loaded = metafab::recipe::load(&recipe).unwrap();
    let pdk = loaded.resolve_pdk(Some(d.join("pdk")), None).unwrap();
    (loaded, pdk)
}

/// The small lens laid out with the committed si_lowloss library solved at 2 harmonics (the
/// convergence record dropped, so every re-solve of the post layer is cheap: these tests
/// check the per-post machinery against itself, not the solver's accuracy); (recipe, PDK).
fn small_lens_rcwa(d: &Path) -> (metafab::recipe::LoadedRecipe, metafab::pdk::Pdk) {
    let pdk = d.join("pdk");
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    std::fs::create_dir_all(pdk.join("materials")).unwrap();
    std::fs::copy(root.join("pdk/rules.toml"), pdk.join("rules.toml")).unwrap();
    for e in std::fs::read_dir(root.join("pdk/materials")).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), pdk.join("materials").join(e.file_name())).unwrap();
    }
    let mut lib: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(root.join("pdk/library_si_lowloss.json")).unwrap(),
    )
    .unwrap();
    lib["harmonics"] = serde_json::json!(2);
    lib.as_object_mut().unwrap().remove("convergence");
    let lib: metafab::pdk::Library = serde_json::from_value(lib).unwrap();
    // The library's tables re-solved at that count (at 532 nm only), so that the layout's
    // lookup, the nominal back-simulation and the solved bias grid are one model.
    use metafab::pdk::build::fabricated;
    let (_, post) = metafab::pdk::build::materials::load_for(&lib.material, &pdk).unwrap();
    let h = Progress::hidden();
    let layer = fabricated::fabricated_layer(&lib, post.clone(), 0.0, &[0.532], &h).unwrap();
    let rot = fabricated::nominal_reference(&lib, post.clone()).unwrap();
    let cover = fabricated::nominal_cover_um(&lib);
    let mut lib = fabricated::assemble(&lib, post, &layer, cover, rot).unwrap();
    lib.material_source = "si_lowloss at 2 harmonics (tests/tolerance.rs)".into();
    std::fs::write(
        pdk.join("library_si_lowloss.json"),
        serde_json::to_string(&lib).unwrap(),
    )
    .unwrap();
    // A lens that focuses on the pixels: 50 um of air, then the recipe's 100 um of fused
    // silica (n 1.46) and 20 um to the pixels, 50 + 100 / 1.46 + 20 = 138.5 um in air.
    let mut design = metafab::design::DesignFile::reference_lens(30.0, 138.5, 0.532, 5);
    design.air_gap_um = Some(50.0);
    std::fs::create_dir_all(d.join("o")).unwrap();
    std::fs::write(
        d.join("o/design.json"),
        serde_json::to_string_pretty(&design).unwrap(),
    )
    .unwrap();
    let recipe = small_recipe(d, &[]);
    run_layout(d, &recipe, &d.join("o"), &[]);
    let loaded = metafab::recipe::load(&recipe).unwrap();
    let pdk = loaded.resolve_pdk(Some(pdk), None).unwrap();
    (loaded, pdk)
}

/// Fields whose aperture shadow (20 um radius) stays on the 30 um metasurface.
fn small_options(model: ErrorModel) -> ToleranceOptions {
    ToleranceOptions {
        fields_deg: vec![0.0, 0.5],
        model,
        ..ToleranceOptions::default()
    }
}

/// The recipe's back-simulation with margins for the small stop's diffraction (a 20 um stop
/// spreads over 700 um of substrate).
fn backsim(loaded: &metafab::recipe::LoadedRecipe) -> metafab::backsim::BacksimOptions {
    metafab::backsim::BacksimOptions {
        edge_margin_um: 80.0,
        ..loaded.recipe.backsim.clone()
    }
}

fn run(
    d: &Path,
    loaded: &metafab::recipe::LoadedRecipe,
    pdk: &metafab::pdk::Pdk,
    opts: &ToleranceOptions,
    samples: usize,
    seed: u64,
    sweep_points: usize,
) -> tolerance::report::ToleranceReport {
    let r = &loaded.recipe;
    tolerance::run(
        &r.system,
        &backsim(loaded),
        opts,
        &loaded.origin(),
        &d.join("o"),
        pdk,
        &RunOptions {
            samples,
            seed,
            sweep_points,
        },
        &Progress::hidden(),
    )
    .unwrap()
}

#[test]
fn zero_error_gives_exactly_the_nominal_back_simulation() {
    let dir = tempdir();
    let d = dir.path();
    let (loaded, pdk) = small_lens(d);
    let opts = small_options(ErrorModel::none());
    let rep = run(d, &loaded, &pdk, &opts, 3, 5, 1);
    // Every sample, and every sweep (none: nothing varies), is the nominal lens bit for bit.
    assert!(rep.tolerances.is_empty());
    for s in &rep.samples {
        assert_eq!(s.cases, rep.nominal, "sample {}", s.index);
        assert_eq!(
            (s.bias_nm, s.cover_delta_um, s.burrs, s.shift_um),
            (0.0, 0.0, 0, 0.0)
        );
    }
    // And the nominal is `metafab backsim`'s, bit for bit, at the same fields and wavelength.
    let r = &loaded.recipe;
    let bo = metafab::backsim::BacksimOptions {
        fields_deg: opts.fields_deg.clone(),
        wavelengths_um: vec![opts.wavelength_um],
        ..backsim(&loaded)
    };
    let bank = metafab::backsim::stage_to(
        &r.system,
        &bo,
        &loaded.origin(),
        &d.join("o"),
        Some(&pdk),
        &d.join("bank"),
        &Progress::hidden(),
    )
    .unwrap();
    assert_eq!(bank.fields.len(), rep.nominal.len());
    for (f, c) in bank.fields.iter().zip(&rep.nominal) {
        assert_eq!(f.angle_deg, c.field_deg);
        assert_eq!(f.strehl_incl_post_loss, c.strehl, "{} deg", c.field_deg);
        assert_eq!(f.efficiency, c.efficiency, "{} deg", c.field_deg);
    }
    assert_eq!(rep.yield_.samples, 3);
    assert_eq!(rep.yield_.passed == 3, rep.nominal_passes);
}

#[test]
fn the_monte_carlo_is_reproducible_from_its_seed() {
    let dir = tempdir();
    let d = dir.path();
    let (loaded, pdk) = small_lens(d);
    // The aperture's errors only (no RCWA), scaled to the 20 um stop: up to 8 burrs of
    // -0.3 to 0.6 um over 4 to 12 deg, up to 0.5 um of decentre and 1 um of overlay.
    let model = ErrorModel {
        bias_nm: 0.0,
        cover_um: 0.0,
        max_burrs: 8,
        burr_height_um: [-0.3, 0.6],
        burr_half_width_deg: [4.0, 12.0],
        decentre_um: 0.5,
        overlay_um: 1.0,
        ..ErrorModel::none()
    };
    let opts = small_options(model);
    let a = run(d, &loaded, &pdk, &opts, 4, 11, 1);
    let b = run(d, &loaded, &pdk, &opts, 4, 11, 1);
    assert_eq!(a, b);
    assert_eq!(
        serde_json::to_vec(&a).unwrap(),
        serde_json::to_vec(&b).unwrap()
    );
    // A shorter run is the longer one's beginning; another seed draws other lenses.
    let short = run(d, &loaded, &pdk, &opts, 2, 11, 0);
    assert_eq!(short.samples[..], a.samples[..2]);
    let other = run(d, &loaded, &pdk, &opts, 2, 12, 0);
    assert_ne!(other.samples[0].shift_um, a.samples[0].shift_um);
    // The errors were drawn, and they move the figures.
    assert!(a.samples.iter().any(|s| s.burrs > 0 && s.shift_um > 0.0));
    assert!(a.samples.iter().all(|s| s.cases != a.nominal));
    // The written report names what it does not model.
    let out = d.join("o/tolerance");
    let files = tolerance::write(&a, &out).unwrap();
    assert!(files.iter().any(|f| f.ends_with("tolerance.json")));
    let text = std::fs::read_to_string(out.join("tolerance.json")).unwrap();
    assert!(
        text.contains("coupling between neighbouring posts"),
        "not_modelled"
    );
    for t in &a.tolerances {
        assert!(t
            .points
            .iter()
            .all(|p| p[0].is_finite() && p[1].is_finite()));
    }
}

#[test]
fn the_yield_interval_is_wilson_s() {
    use metafab::tolerance::report::wilson;
    // 50 of 100: 0.5 -+ 1.96 sqrt(0.25 / 100 + 1.96^2 / 40000) / (1 + 1.96^2 / 100).
    let [lo, hi] = wilson(50, 100);
    assert!(
        (lo - 0.40383).abs() < 1e-5 && (hi - 0.59617).abs() < 1e-5,
        "{lo} {hi}"
    );
    // All pass: the lower end is n / (n + z^2).
    let z2 = 1.959_963_984_540_054f64.powi(2);
    let [lo, hi] = wilson(100, 100);
    assert!(
        (lo - 100.0 / (100.0 + z2)).abs() < 1e-12 && hi == 1.0,
        "{lo}"
    );
    assert_eq!(wilson(0, 10)[0], 0.0);
}

#[test]
fn every_window_is_even_and_five_smooth() {
    // An odd smooth size plus one need not be smooth (1875 -> 1876 = 4 x 7 x 67): the
    // sampling steps to the next even smooth size instead.
    let dir = tempdir();
    let d = dir.path();
    let recipe = small_recipe(d, &[]);
    let loaded = metafab::recipe::load(&recipe).unwrap();
    let r = &loaded.recipe;
    let design = metafab::design::DesignFile::reference_lens(30.0, 22.2, 0.532, 5);
    let lib = metafab::backsim::synthetic::synthetic_library();
    let mut sizes = std::collections::BTreeSet::new();
    for k in 0..400 {
        let mut s = metafab::backsim::setup(&r.system, &r.backsim, &design, 100.0, &lib);
        s.aperture_radius_um = 100.0 + 0.37 * k as f64;
        let n = s.sampling().unwrap().n;
        let mut m = n;
        for p in [2, 3, 5] {
            while m % p == 0 {
                m /= p;
            }
        }
        assert!(n % 2 == 0 && m == 1, "n = {n}");
        sizes.insert(n);
    }
    assert!(sizes.len() > 5);
}

/// RCWA (about a minute): posts 0 and 1 of si_lowloss are 61 and 78 nm wide; biased by the
/// 17 nm between them, post 0's layer is post 1's (same solves, same harmonic counts at
/// 532 nm), and its phase moves by the library's step, phi_1 - phi_0.
#[test]
fn a_bias_of_the_library_step_makes_each_post_its_neighbour() {
    use metafab::pdk::build::fabricated;
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let l = metafab::pdk::Library::load(root.join("pdk/library_si_lowloss.json")).unwrap();
    let (_, post) =
        metafab::pdk::build::materials::load_for(&l.material, &root.join("pdk")).unwrap();
    let step_nm = (l.posts[1].diameter_um - l.posts[0].diameter_um) * 1e3;
    let h = Progress::hidden();
    let layer = fabricated::fabricated_layer(&l, post.clone(), step_nm, &[0.532], &h).unwrap();
    let rot = fabricated::nominal_reference(&l, post.clone()).unwrap();
    let cover = fabricated::nominal_cover_um(&l);
    let f = fabricated::assemble(&l, post, &layer, cover, rot).unwrap();
    let iw = l
        .table
        .wavelengths_um
        .iter()
        .position(|&w| (w - 0.532).abs() < 1e-12)
        .unwrap();
    let (ln, lf) = (l.layer.as_ref().unwrap(), f.layer.as_ref().unwrap());
    for a in 0..l.table.angles_deg.len() {
        for (tn, tf) in [(&ln.t_te, &lf.t_te), (&ln.t_tm, &lf.t_tm)] {
            let (x, y) = (tn[1][iw][a], tf[0][0][a]);
            assert!(
                (x[0] - y[0]).hypot(x[1] - y[1]) < 1e-9,
                "angle {}: post 1 {x:?}, post 0 biased {y:?}",
                l.table.angles_deg[a]
            );
        }
    }
    let dphi = f.posts[0].phase_rad - l.posts[0].phase_rad;
    let step = l.posts[1].phase_rad - l.posts[0].phase_rad;
    assert!((dphi - step).abs() < 1e-9, "{dphi} vs the step {step}");
    assert!((f.posts[0].transmission - l.posts[1].transmission).abs() < 1e-9);
}

/// The figures of the sweeps of `name` in `r`: (error value, strehl, efficiency) per point.
fn sweep_of(r: &tolerance::report::ToleranceReport, name: &str) -> Vec<(f64, Vec<f64>, Vec<f64>)> {
    let t = r
        .tolerances
        .iter()
        .find(|t| t.error == name)
        .unwrap_or_else(|| panic!("no {name} sweep"));
    t.points
        .iter()
        .zip(&t.strehl)
        .zip(&t.efficiency)
        .map(|((p, s), e)| (p[0], s.clone(), e.clone()))
        .collect()
}

#[test]
fn the_per_post_error_at_sigma_zero_runs_the_global_bias_s_tables_exactly() {
    // The bias sweep of a model with the per-post error (each sweep point at sigma 0 runs the
    // interleaved library of 3 equal levels, every site mapped to entry k x 3 + level) against
    // the same sweep of a model without it (the plain library, the masks' posts as read): the
    // same numbers, bit for bit. A wrong entry order or site mapping would mix posts.
    let dir = tempdir();
    let d = dir.path();
    let (loaded, pdk) = small_lens_rcwa(d);
    let plain = ErrorModel {
        bias_nm: 2.5,
        ..ErrorModel::none()
    };
    let leveled = ErrorModel {
        post_sigma_nm: 1.0,
        post_levels: 3,
        ..plain.clone()
    };
    let a = run(d, &loaded, &pdk, &small_options(plain), 1, 3, 1);
    let b = run(d, &loaded, &pdk, &small_options(leveled), 1, 3, 1);
    let (sa, sb) = (sweep_of(&a, "bias_nm"), sweep_of(&b, "bias_nm"));
    assert_eq!(sa.len(), 3);
    assert_eq!(sa, sb);
    // The grid reached 2.5 + sqrt(3) x 1 nm for the leveled model (and no further).
    assert_eq!(a.response_biases_nm, vec![-2.5, 0.0, 2.5]);
    assert_eq!(b.response_biases_nm, vec![-5.0, -2.5, 0.0, 2.5, 5.0]);
    // And the sigma sweep moved the figures away from the nominal.
    let s = sweep_of(&b, "post_sigma_nm");
    assert_eq!(s.len(), 2);
    assert_eq!(s[0].0, 0.0);
    assert_ne!(s[1].2, s[0].2);
}

#[test]
fn the_per_post_error_s_mean_is_the_coherent_field() {
    // Independent per-post errors scatter light out of the focus; what stays is the mean
    // field: each post's transmission averaged over its diameter distribution. With the
    // plane-wave exit (each site multiplied by its post's table entry) the mean of the random
    // masks' field is exactly the field of the mean-field library, and the random masks'
    // efficiency is the mean field's plus the incoherent light that lands in the focal disc
    // (a fraction of the scattered power of order the disc's share of the window) plus
    // fluctuations of order 1 / sqrt(posts).
    let dir = tempdir();
    let d = dir.path();
    let (loaded, pdk) = small_lens_rcwa(d);
    let model = ErrorModel {
        post_sigma_nm: 6.0,
        post_levels: 5,
        ..ErrorModel::none()
    };
    let opts = small_options(model);
    let r = &loaded.recipe;
    let bo = metafab::backsim::BacksimOptions {
        exit_model: metafab::backsim::options::ExitModel::PlaneWave,
        ..backsim(&loaded)
    };
    let plan = tolerance::plan(
        &r.system,
        &bo,
        &opts,
        &loaded.origin(),
        &d.join("o"),
        &pdk,
        &Progress::hidden(),
    )
    .unwrap();
    let mut w = plan.worker();
    let mut s = ErrorModel::none().draw(1, 0, fabricated_cover(&pdk));
    s.post_sigma_nm = 0.0;
    // The error-free lens on the same tables (assembled from the solved grid at bias 0).
    let nominal = plan
        .run_tables(
            &plan.mean_field(&s).unwrap(),
            plan.source(),
            &s,
            false,
            &mut w,
        )
        .unwrap();
    s.post_sigma_nm = 6.0;
    let mean = plan.mean_field(&s).unwrap();
    let coherent = plan
        .run_tables(&mean, plan.source(), &s, false, &mut w)
        .unwrap();
    for key in [1u64, 2, 3] {
        s.post_key = key;
        let random = plan.run_sample(&s, false, &mut w).unwrap();
        for ((n, c), x) in nominal.iter().zip(&coherent).zip(&random) {
            let drop = n.efficiency - c.efficiency;
            eprintln!(
                "field {} key {key}: efficiency nominal {:.5} mean field {:.5} random {:.5}; strehl {:.5} {:.5} {:.5}",
                n.field_deg, n.efficiency, c.efficiency, x.efficiency, n.strehl, c.strehl, x.strehl
            );
            assert!(drop > 0.01, "the error must matter: {drop}");
            assert!(
                (x.efficiency - c.efficiency).abs() < 0.05 * drop,
                "field {}: random {} vs mean field {} (drop {drop})",
                n.field_deg,
                x.efficiency,
                c.efficiency
            );
        }
    }
}

/// The nominal cover of the PDK's library (um).
fn fabricated_cover(pdk: &metafab::pdk::Pdk) -> f64 {
    metafab::pdk::build::fabricated::nominal_cover_um(&pdk.library)
}

#[test]
fn bad_input_is_a_one_line_error_and_writes_nothing() {
    let dir = tempdir();
    let d = dir.path();
    let pdk = test_pdk(d);
    let out = d.join("o");
    let run = |recipe: &Path, extra: &[&str]| {
        let mut args = vec![
            "--quiet",
            "tolerance",
            recipe.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--pdk",
            pdk.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        let o = metafab(d, &args);
        let err = String::from_utf8_lossy(&o.stderr).to_string();
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        assert!(!out.join("tolerance").exists(), "{extra:?} wrote output");
        err
    };
    let recipe = small_recipe(d, &[]);
    // No nominal run in the folder: the command says which file and what to run.
    let e = run(&recipe, &[]);
    assert!(
        e.contains("design.json") && e.contains("metafab run"),
        "{e}"
    );
    // A field beyond the lens's field of view, a range beyond what is allowed.
    for (from, to, key) in [
        (
            "fields_deg = [0.0, 40.0, 70.0]",
            "fields_deg = [0.0, 80.0]",
            "tolerance.fields_deg",
        ),
        (
            "bias_nm = 10.0 ",
            "bias_nm = 40.0 ",
            "tolerance.model.bias_nm",
        ),
        (
            "burr_height_um = [-0.75, 3.0]",
            "burr_height_um = [3.0, -0.75]",
            "tolerance.model.burr_height_um",
        ),
    ] {
        let bad = small_recipe(d, &[(from, to)]);
        let e = run(&bad, &[]);
        assert!(e.contains(key) && e.contains("small.toml"), "{key}: {e}");
    }
    let recipe = small_recipe(d, &[]);
    design_json(&out, 30.0, false);
    let e = run(&recipe, &["--samples", "0"]);
    assert!(e.contains("--samples"), "{e}");
}
