//! Lens design stage: real-ray tracing of the aperture / substrate / metasurface / cover-glass
//! system and optimisation of an even polynomial phase (and optionally the air gap) for minimum
//! RMS spot radius over the field of view, holding the recipe's NA when the air gap is free.
//! Spots are judged against the Airy radius of the traced NA. Entry point: [`run`].

pub mod analysis;
pub mod file;
pub mod lm;
pub mod merit;
pub mod optimise;
mod options;
pub mod penalty;
mod phase;
pub mod plots;
pub mod profile;
pub mod pupil;
pub mod ray;
pub mod report;
pub mod system;
pub mod trace;

pub use file::DesignFile;
pub use options::DesignOptions;
pub use phase::EvenPhase;

use crate::error::{Error, Result};
use crate::progress::Progress;
use crate::system::{Origin, System};
use analysis::{coverage, coverage_fields, footprint, footprint_rays, local_incidence, sampling};
use merit::spots;
use nalgebra::Vector2;
use optimise::{optimise, optimise_from, params, Optimum};
use penalty::PenaltyOutcome;
use pupil::{rings, PupilDensity};
use report::{
    ConvergenceRow, Definitions, DesignReport, FieldReport, LocalIncidence, MeritReport,
    PupilReport,
};
use std::path::Path;
use system::LensSystem;
use trace::{field_direction, trace};

/// Pupil densities of the convergence check (rings; spokes are three per ring, at least 8).
const CONVERGENCE_RINGS: [usize; 7] = [2, 3, 4, 6, 8, 12, 24];

/// Optimise the recipe's design and build its report (nothing is written).
pub fn design(
    system: &System,
    opts: &DesignOptions,
    origin: &Origin,
    progress: &Progress,
) -> Result<(DesignReport, Optimum)> {
    let sys0 = LensSystem::from_recipe(system)?;
    let fields_opt = opts.optimisation_fields(system.optics.half_fov_deg);
    // The NA is held when the air gap is free, so the pixels can follow the focus; with the gap
    // fixed, the focus fixes the NA and the target is only reported beside what was traced.
    let gap_free = system.sensor.optimise_air_gap;
    let p = params(
        &sys0,
        opts,
        gap_free,
        gap_free.then_some(system.optics.na_eff),
    );
    progress.set_message("spots");
    // Stage 1: spots only. Stage 2 (if the penalty is on): from stage 1's optimum, with the
    // sampling penalty; kept only if the spots stay within the budget.
    let mut plain = opts.clone();
    plain.sampling_penalty.weight_um2 = 0.0;
    let opt0 = optimise(&sys0, &p, opts.seed, &fields_opt, &plain, progress)?;
    let pupil = rings(sys0.stop_radius_um, opts.pupil);
    let max_rms = |o: &Optimum| {
        spots(
            &sys0.with_air_gap(o.air_gap_um),
            &o.phase,
            &fields_opt,
            &pupil,
        )
        .iter()
        .map(|s| s.rms_um)
        .fold(0.0, f64::max)
    };
    let rms0 = max_rms(&opt0);
    let pen = opts.sampling_penalty;
    let (opt, outcome) = if pen.is_active() {
        progress.set_message("sampling");
        let opt1 = optimise_from(
            &sys0,
            &p,
            (&opt0.phase, opt0.air_gap_um),
            &fields_opt,
            opts,
            progress,
        )?;
        let rms1 = max_rms(&opt1);
        let na1 = traced_na(&sys0.with_air_gap(opt1.air_gap_um), &opt1.phase)?;
        let budget = pen.rms_budget_airy * airy_radius_um(sys0.wavelength_um, na1);
        if rms1 <= budget {
            let note =
                format!("kept: largest RMS {rms1:.4} um is within the budget {budget:.4} um");
            (
                opt1,
                PenaltyOutcome {
                    applied: true,
                    note,
                    unpenalised_max_rms_um: rms0,
                    penalised_max_rms_um: Some(rms1),
                },
            )
        } else {
            // Say why: when the unpenalised design itself is over the budget, no penalised
            // design can be kept, whatever the weight.
            let why = if rms0 > budget {
                format!(
                    "; the unpenalised design's {rms0:.4} um is over it too, so no penalised design can be kept"
                )
            } else {
                String::new()
            };
            let note = format!(
                "rejected: largest RMS {rms1:.4} um exceeds the budget {budget:.4} um{why}; \
                 the unpenalised design is reported with its aliased_radius_um \
                 (null when no ray crosses a radius with fewer than 2 sites per 2 pi)"
            );
            (
                opt0,
                PenaltyOutcome {
                    applied: false,
                    note,
                    unpenalised_max_rms_um: rms0,
                    penalised_max_rms_um: Some(rms1),
                },
            )
        }
    } else {
        (
            opt0,
            PenaltyOutcome {
                applied: false,
                note: "off (weight 0)".to_string(),
                unpenalised_max_rms_um: rms0,
                penalised_max_rms_um: None,
            },
        )
    };
    progress.finish();
    let report = evaluate(system, opts, origin, &opt, &fields_opt, outcome)?;
    Ok((report, opt))
}

/// The report of a given design (phase and air gap) of a recipe.
pub fn evaluate(
    system: &System,
    opts: &DesignOptions,
    origin: &Origin,
    opt: &Optimum,
    fields_opt: &[f64],
    penalty: PenaltyOutcome,
) -> Result<DesignReport> {
    let s = system;
    let sys = LensSystem::from_recipe(s)?.with_air_gap(opt.air_gap_um);
    let phase = &opt.phase;
    let na_traced = traced_na(&sys, phase)?;
    let airy = airy_radius_um(sys.wavelength_um, na_traced);
    let pupil = rings(sys.stop_radius_um, opts.pupil);
    let field_spots = spots(&sys, phase, &opts.fields_deg, &pupil);
    let mut fields = Vec::with_capacity(field_spots.len());
    for sp in &field_spots {
        let chief =
            trace(&sys, phase, field_direction(sp.angle_deg), Vector2::zeros()).map_err(|l| {
                Error::numerical(
                    "design",
                    format!("the chief ray of {} deg is lost ({l:?})", sp.angle_deg),
                )
            })?;
        let fp_rays = footprint_rays(&sys, phase, sp.angle_deg);
        let w: f64 = sp.rays.iter().map(|x| x.1).sum();
        let mean_inc = sp
            .rays
            .iter()
            .map(|(p, wt)| wt * p.incidence_rad)
            .sum::<f64>()
            / w;
        fields.push(FieldReport {
            angle_deg: sp.angle_deg,
            rms_spot_um: sp.rms_um,
            airy_radius_um: airy,
            image_height_um: sp.centroid.x.abs(),
            chief_ray_hit_um: chief.metasurface.x,
            chief_ray_image_um: chief.image.x,
            footprint: footprint(&fp_rays),
            mean_incidence_deg: mean_inc.to_degrees(),
            lost_rays: sp.lost.len(),
        });
    }
    let cov_fields = coverage_fields(s.optics.half_fov_deg);
    let cov = coverage(&sys, phase, &cov_fields);
    let fps: Vec<_> = cov.iter().filter_map(|c| footprint(c)).collect();
    let samp = sampling(phase, sys.wavelength_um, opts.lattice_pitch_um, &fps);
    let rows = local_incidence(&cov, sys.metasurface_radius_um, opts.incidence_step_um);
    let spot_term: f64 = spots(&sys, phase, fields_opt, &pupil)
        .iter()
        .map(|x| x.rms_um * x.rms_um)
        .sum();
    // Pupil convergence of the final design.
    let mut conv: Vec<ConvergenceRow> = CONVERGENCE_RINGS
        .iter()
        .map(|&n| {
            let d = PupilDensity {
                rings: n,
                spokes: (3 * n).max(8),
            };
            let sp = spots(&sys, phase, &opts.fields_deg, &rings(sys.stop_radius_um, d));
            ConvergenceRow {
                density: d,
                rms_spot_um: sp.iter().map(|x| x.rms_um).collect(),
                max_rel_diff_from_densest: 0.0,
            }
        })
        .collect();
    let densest = conv
        .last()
        .map(|c| c.rms_spot_um.clone())
        .unwrap_or_default();
    for c in &mut conv {
        c.max_rel_diff_from_densest = c
            .rms_spot_um
            .iter()
            .zip(&densest)
            .map(|(a, b)| ((a - b) / b).abs())
            .fold(0.0, f64::max);
    }
    Ok(DesignReport {
        recipe: origin.name.to_string(),
        version: origin.version.to_string(),
        wavelength_um: sys.wavelength_um,
        metasurface_diameter_um: s.metasurface.diameter_um,
        na_target: s.optics.na_eff,
        na_target_held: s.sensor.optimise_air_gap,
        na_traced,
        airy_radius_um: airy,
        substrate_index: sys.n_substrate,
        cover_glass_index: sys.n_cover,
        air_gap_um: opt.air_gap_um,
        air_gap_optimised: s.sensor.optimise_air_gap,
        sensor_distance_um: sys.sensor_distance_um(),
        phase: phase.clone(),
        fields,
        max_local_deflection: samp.max_local_deflection,
        aliased_radius_um: samp.aliased_radius_um,
        sampling: samp,
        local_incidence: LocalIncidence {
            definition: "rays of a 41 x 41 stop grid plus 128 rim rays per field, fields 0 to \
                         half-FOV in 1 deg steps weighted equally; binned by radius on the \
                         metasurface, bins [r - step/2, r + step/2); angle to the axis in the \
                         substrate"
                .to_string(),
            step_um: opts.incidence_step_um,
            fields_deg: cov_fields,
            rows,
        },
        pupil: PupilReport {
            scheme: "rings at Gauss-Legendre nodes in rho^2 times equally spaced spokes, \
                     area weights"
                .to_string(),
            density: opts.pupil,
            rays_per_field: opts.pupil.rays(),
            convergence: conv,
        },
        merit: MeritReport {
            definition: "sum over fields of RMS^2 (RMS about the field's centroid on the \
                         pixel plane, fields weighted equally); when the sampling penalty is \
                         applied, plus weight/M sum_j max(0, D(r_j) - (1 - margin) \
                         lambda/(2p))^2 over M radii out to the outermost ray"
                .to_string(),
            value_um2: opt.lm.merit,
            spot_term_um2: spot_term,
            sampling_term_um2: (opt.lm.merit - spot_term).max(0.0),
            sampling_penalty: opts.sampling_penalty,
            sampling_penalty_outcome: penalty,
            fields_deg: fields_opt.to_vec(),
            seed: opts.seed,
            iterations: opt.lm.iterations,
            evaluations: opt.lm.evaluations,
            converged: opt.lm.converged,
        },
        plots: Vec::new(),
        definitions: Definitions::default(),
    })
}

/// The NA the lens has: n sin u at the pixels of the on-axis ray through the stop's edge.
pub fn traced_na(sys: &LensSystem, phase: &EvenPhase) -> Result<f64> {
    trace(
        sys,
        phase,
        field_direction(0.0),
        Vector2::new(sys.stop_radius_um, 0.0),
    )
    .map(|r| r.image_direction.norm())
    .map_err(|l| {
        Error::numerical(
            "design",
            format!("the on-axis marginal ray is lost ({})", l.describe()),
        )
    })
}

/// The Airy radius `0.61 lambda / NA` (um) the design's spots are judged against, at the
/// traced NA ([`traced_na`]).
pub fn airy_radius_um(wavelength_um: f64, na: f64) -> f64 {
    0.61 * wavelength_um / na
}

/// The stage: optimise, write `out_dir/design.json` and the figures, return the report.
pub fn run(
    system: &System,
    opts: &DesignOptions,
    origin: &Origin,
    out_dir: &Path,
    progress: &Progress,
) -> Result<DesignReport> {
    let (mut report, opt) = design(system, opts, origin, progress)?;
    let sys = LensSystem::from_recipe(system)?.with_air_gap(opt.air_gap_um);
    report.plots = plots::write_all(out_dir, opts, &sys, &report)?;
    crate::io::write_json(out_dir.join("design.json"), &report)?;
    Ok(report)
}
