//! Studies behind the design choices, on the reference recipe: RMS against the number of
//! phase terms, the two seeds, the pupil density used by the optimiser, and the sampling
//! penalty off and on. Writes `reports/design/studies.json` and figures beside it.
//!
//! `cargo run --release --example design_studies`

use metafab::design::analysis::deflection;
use metafab::design::merit::spots;
use metafab::design::optimise::{optimise, params, Optimum, Seed};
use metafab::design::pupil::{rings, PupilDensity};
use metafab::design::system::LensSystem;
use metafab::design::DesignOptions;
use metafab::plot::{line_chart, Series};
use metafab::progress::Progress;
use serde_json::json;

/// Outermost radius rays hit on the reference metasurface (um), from design.json.
const R_RAY_MAX_UM: f64 = 698.19;

struct Eval {
    rms: Vec<f64>,
    max_rms: f64,
    spot_merit: f64,
    rim_deflection: f64,
}

fn eval(sys: &LensSystem, o: &DesignOptions, opt: &Optimum, merit_fields: &[f64]) -> Eval {
    let s = sys.with_air_gap(opt.air_gap_um);
    let dense = rings(
        sys.stop_radius_um,
        PupilDensity {
            rings: 24,
            spokes: 72,
        },
    );
    let rms: Vec<f64> = spots(&s, &opt.phase, &o.fields_deg, &dense)
        .iter()
        .map(|x| x.rms_um)
        .collect();
    let spot_merit = spots(&s, &opt.phase, merit_fields, &dense)
        .iter()
        .map(|x| x.rms_um * x.rms_um)
        .sum();
    Eval {
        max_rms: rms.iter().copied().fold(0.0, f64::max),
        rms,
        spot_merit,
        rim_deflection: deflection(&opt.phase, sys.wavelength_um, R_RAY_MAX_UM),
    }
}

fn main() -> metafab::Result<()> {
    let rec = metafab::recipe::load("layouts/fisheye140.toml")?;
    let base = rec.recipe.design.clone();
    let sys = LensSystem::from_recipe(&rec.recipe.system)?;
    let fields = base.optimisation_fields(rec.recipe.system.optics.half_fov_deg);
    let hidden = Progress::hidden();
    let gap_free = rec.recipe.system.sensor.optimise_air_gap;
    // As the design stage: the recipe's NA held when the air gap is free.
    let na = gap_free.then_some(rec.recipe.system.optics.na_eff);

    // RMS against the number of terms (both seeds each).
    let mut terms_rows = Vec::new();
    let mut terms_pts = Vec::new();
    println!("terms  seed        max RMS (um)  spot merit (um^2)  rim deflection  gap (um)");
    for terms in 1..=8 {
        let mut o = base.clone();
        o.phase_terms = terms;
        let p = params(&sys, &o, gap_free, na);
        for seed in [Seed::Quadratic, Seed::Hyperbolic] {
            let opt = optimise(&sys, &p, seed, &fields, &o, &hidden)?;
            let e = eval(&sys, &o, &opt, &fields);
            println!(
                "{terms:>5}  {seed:<10?}  {:>12.4}  {:>17.5}  {:>14.5}  {:>8.3}",
                e.max_rms, e.spot_merit, e.rim_deflection, opt.air_gap_um
            );
            if seed == Seed::Quadratic {
                terms_pts.push((terms as f64, e.max_rms));
            }
            terms_rows.push(json!({
                "terms": terms, "seed": seed, "max_rms_spot_um": e.max_rms,
                "rms_spot_um": e.rms, "spot_merit_um2": e.spot_merit,
                "rim_deflection": e.rim_deflection, "air_gap_um": opt.air_gap_um,
                "iterations": opt.lm.iterations, "converged": opt.lm.converged,
                "coefficients_rad": opt.phase.coefficients_rad,
            }));
        }
    }

    // The two seeds at the default settings.
    let p = params(&sys, &base, gap_free, na);
    let a = optimise(&sys, &p, Seed::Quadratic, &fields, &base, &hidden)?;
    let b = optimise(&sys, &p, Seed::Hyperbolic, &fields, &base, &hidden)?;
    let max_rel_coeff = a
        .phase
        .coefficients_rad
        .iter()
        .zip(&b.phase.coefficients_rad)
        .map(|(x, y)| (x - y).abs() / a.phase.coefficients_rad[0].abs())
        .fold(0.0, f64::max);
    println!(
        "seeds: merit {:.10} vs {:.10}, gap {:.6} vs {:.6} um, max |da_i|/|a_1| {:.2e}",
        a.lm.merit, b.lm.merit, a.air_gap_um, b.air_gap_um, max_rel_coeff
    );
    let seeds = json!({
        "quadratic": { "merit_um2": a.lm.merit, "air_gap_um": a.air_gap_um,
            "coefficients_rad": a.phase.coefficients_rad, "iterations": a.lm.iterations },
        "hyperbolic": { "merit_um2": b.lm.merit, "air_gap_um": b.air_gap_um,
            "coefficients_rad": b.phase.coefficients_rad, "iterations": b.lm.iterations },
        "max_coefficient_difference_over_a1": max_rel_coeff,
    });

    // Pupil density used by the optimiser, evaluated with a dense pupil.
    let mut pupil_rows = Vec::new();
    let mut pupil_pts = Vec::new();
    println!("optimiser pupil (rings x spokes)  max RMS at 24 x 72 (um)  spot merit");
    for n in [2usize, 3, 4, 6, 8, 12, 16] {
        let mut o = base.clone();
        o.pupil = PupilDensity {
            rings: n,
            spokes: 3 * n,
        };
        let opt = optimise(&sys, &p, Seed::Quadratic, &fields, &o, &hidden)?;
        let e = eval(&sys, &o, &opt, &fields);
        println!(
            "{:>14} x {:<16} {:>22.6}  {:.8}",
            n,
            3 * n,
            e.max_rms,
            e.spot_merit
        );
        pupil_pts.push(((n * 3 * n) as f64, e.max_rms));
        pupil_rows.push(json!({
            "rings": n, "spokes": 3 * n, "rays_per_field": 3 * n * n,
            "max_rms_spot_um_dense": e.max_rms, "spot_merit_um2_dense": e.spot_merit,
            "rms_spot_um_dense": e.rms,
        }));
    }

    // Sampling penalty off and on.
    let mut pen_rows = Vec::new();
    for w in [0.0, 1e6] {
        let mut o = base.clone();
        o.sampling_penalty.weight_um2 = w;
        let opt = optimise(&sys, &p, Seed::Quadratic, &fields, &o, &hidden)?;
        let e = eval(&sys, &o, &opt, &fields);
        println!(
            "penalty weight {w:e}: max RMS {:.4} um, spot merit {:.5}, rim deflection {:.5}, sensor {:.2} um",
            e.max_rms,
            e.spot_merit,
            e.rim_deflection,
            sys.with_air_gap(opt.air_gap_um).sensor_distance_um()
        );
        pen_rows.push(json!({
            "weight_um2": w, "max_rms_spot_um": e.max_rms, "rms_spot_um": e.rms,
            "spot_merit_um2": e.spot_merit, "rim_deflection": e.rim_deflection,
            "air_gap_um": opt.air_gap_um,
        }));
    }

    let dir = std::path::Path::new("reports/design");
    line_chart(
        dir.join("rms_vs_terms"),
        "Max RMS spot radius (about the centroid) over 0-70 deg vs number of phase terms",
        "even polynomial terms",
        "max RMS (um)",
        &[Series::line("max RMS, dense pupil", terms_pts)],
    )?;
    line_chart(
        dir.join("rms_vs_pupil"),
        "Max RMS (evaluated at 24 x 72) of the design optimised with a given pupil",
        "rays per field in the optimiser",
        "max RMS (um)",
        &[Series::line("max RMS", pupil_pts)],
    )?;
    metafab::io::write_json(
        dir.join("studies.json"),
        &json!({
            "recipe": "layouts/fisheye140.toml",
            "command": "cargo run --release --example design_studies",
            "evaluation_pupil": "24 rings x 72 spokes",
            "rms_vs_terms": terms_rows,
            "seeds": seeds,
            "optimiser_pupil": pupil_rows,
            "sampling_penalty": pen_rows,
        }),
    )?;
    println!("wrote reports/design/studies.json, rms_vs_terms.*, rms_vs_pupil.*");
    Ok(())
}
