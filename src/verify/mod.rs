//! Verification from the GDS as written: reads `metasurface.gds` and `aperture.gds` back with
//! our own reader ([`gds_read`]), walks the hierarchy once without flattening to place every
//! post on a site grid ([`drc::sites`]), then checks the design rules ([`drc`]) and the phase
//! error against `design.json` ([`phase_error`]), and writes `drc.json`, `phase_error.json`,
//! `verify.md` and figures ([`report`], [`plots`]).
//!
//! **Invariant:** the verifier reads the GDS as written, never the in-memory layout: it uses
//! only the files, the PDK and the design's phase.

pub mod drc;

pub mod options;
pub mod phase_error;
pub mod plots;
pub mod report;

pub use options::{NeighbourSearch, VerifyOptions};

use crate::design::DesignFile;
use crate::error::{Error, Result};
use crate::gds::read::{self as gds_read, GdsLibrary, Hierarchy};
use crate::mask::geometry;
use crate::mask::sites::{OtherPoly, Posts};
use crate::pdk::Pdk;
use crate::progress::Progress;
use drc::spacing::Units;
use drc::Findings;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// File names read and written ([`crate::io::names`]).
pub use crate::io::names::{
    APERTURE_GDS, DESIGN_JSON, DRC_JSON, METASURFACE_GDS, PHASE_JSON, VERIFY_MD,
};

/// What the stage needs besides the files in `dir`.
pub struct VerifyInputs<'a> {
    pub pdk: &'a Pdk,
    /// Metasurface diameter (um).
    pub metasurface_diameter_um: f64,
    /// Aperture diameter (um).
    pub aperture_diameter_um: f64,
    /// Folder with the masks and `design.json`; reports are written here.
    pub dir: PathBuf,
    /// Evaluate each post's realised phase at the local incidence angle of `design.json`'s
    /// `local_incidence` table (the recipe's `layout.use_local_angle`: the incidence the posts
    /// were chosen for), instead of at normal incidence.
    pub use_local_angle: bool,
    /// The recipe design.json must belong to (`None`: not checked, for hand-made files).
    pub owner: Option<crate::design::file::DesignOwner>,
    /// The recipe's stack, field of view and sensor, for the stray light through the aperture
    /// face's clear areas (`None`: the clear areas are listed, their light not traced).
    pub stack: Option<crate::straylight::StackSpec>,
}

/// Seconds spent per step.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Timings {
    pub read_s: f64,
    pub place_s: f64,
    pub rules_s: f64,
    pub gaps_s: f64,
    pub aperture_s: f64,
    pub phase_s: f64,
    pub stray_s: f64,
    pub reports_s: f64,
    pub total_s: f64,
}

/// The stage's outcome.
pub struct VerifyOutcome {
    pub drc: drc::DrcReport,
    pub phase: Option<phase_error::PhaseErrorReport>,
    /// Why there is no phase report (when `phase` is `None`).
    pub phase_note: String,
    pub timings: Timings,
    pub files: Vec<PathBuf>,
}

/// Both reports computed in memory, before writing.
pub struct Checked {
    pub drc: drc::DrcReport,
    pub phase: Option<phase_error::PhaseErrorReport>,
    /// Why there is no phase report (when `phase` is `None`).
    pub phase_note: String,
    /// The aperture face's clear areas and the light they send to the sensor.
    pub stray: Option<crate::straylight::StrayReport>,
    pub timings: Timings,
}

fn layer_of(pdk: &Pdk, role: &str) -> Result<(i16, i16)> {
    let l = pdk.rules.layer(role)?;
    Ok((l.layer, l.datatype))
}

/// Read a mask file and check its database unit against the PDK's.
fn read_gds(path: &Path, opts: &VerifyOptions, dbu_nm: f64) -> Result<GdsLibrary> {
    crate::mask::read::read_mask(path, &opts.mask.read, dbu_nm)
}

/// One `unknown_layer` violation per polygon on a layer the PDK's layer map does not name.
fn unknown_layers(
    polys: &[OtherPoly],
    known: &[(i16, i16)],
    face: &str,
    u: Units,
    f: &mut drc::Findings,
) {
    for p in polys.iter().filter(|p| !known.contains(&p.layer)) {
        f.push(drc::Violation {
            rule: "unknown_layer",
            position_um: u.um(geometry::centroid(&p.verts)),
            lattice_index: None,
            measured: p.layer.0 as f64,
            limit: 0.0,
            unit: "layer",
            note: format!(
                "{face}layer {}/{} is not in the PDK layer map",
                p.layer.0, p.layer.1
            ),
        });
    }
}

/// Run every check on the masks in `inputs.dir` (design.json optional: without it no phase
/// report). Nothing is written.
pub fn check(inputs: &VerifyInputs, opts: &VerifyOptions, progress: &Progress) -> Result<Checked> {
    let t0 = Instant::now();
    let mut tm = Timings::default();
    let pdk = inputs.pdk;
    let dbu_nm = pdk.rules.dbu_nm as f64;
    let u = Units { dbu_nm };
    let dbu_um = dbu_nm * 1e-3;
    let pitch = crate::mask::read::pitch_dbu(pdk)?;
    let radius = inputs.metasurface_diameter_um / 2.0 / dbu_um;
    let ms_path = inputs.dir.join(METASURFACE_GDS);
    progress.set_message("read and place posts");
    let read =
        crate::mask::read::read_posts(&ms_path, pdk, inputs.metasurface_diameter_um, &opts.mask)?;
    tm.read_s = read.read_s;
    let (lib, shapes, grid, placed) = (read.lib, read.shapes, read.grid, read.placed);
    let lattice_tol = opts.mask.lattice_tol_nm / dbu_nm;
    let pv = pdk.rules.post_vertices as usize;
    let posts = Posts::new(&shapes, grid, placed.irregular);
    tm.place_s = read.place_s;
    progress.inc(1);

    let t = Instant::now();
    progress.set_message("post rules");
    let mut f = Findings::new(opts.max_examples);
    let names: Vec<String> = lib.cells.iter().map(|c| c.name.clone()).collect();
    let r = &pdk.rules.rules;
    let drawn_nm = pdk.drawn_diameters_nm();
    let post_rules = drc::posts::PostRules {
        min_feature_nm: r.min_feature_um * 1000.0,
        max_aspect: r.max_aspect_ratio,
        height_nm: pdk.library.cell.post_height_um * 1000.0,
        drawn_nm: &drawn_nm,
        post_vertices: pv,
        match_tol_nm: opts.mask.library_match_tol_nm,
        grid_tol_dbu: opts.grid_tol_dbu,
    };
    drc::posts::run(&posts, &shapes, &names, &post_rules, u, &mut f);
    drc::occupancy::run(&posts, radius, lattice_tol, u, &mut f);
    let keep_l = layer_of(pdk, "keepout")?;
    let marks_l = layer_of(pdk, "marks")?;
    let known: Vec<(i16, i16)> = pdk
        .rules
        .layers
        .values()
        .map(|l| (l.layer, l.datatype))
        .collect();
    let keepouts: Vec<&OtherPoly> = placed.others.iter().filter(|p| p.layer == keep_l).collect();
    drc::keepout::run(&posts, &keepouts, u, &mut f);
    unknown_layers(&placed.others, &known, "", u, &mut f);
    let skipped: u64 = lib.cells.iter().map(|c| c.skipped).sum();
    if skipped > 0 {
        f.add_count("unsupported_element", skipped);
    }
    if placed.irregular_overflow > 0 {
        f.add_count("irregular_overflow", placed.irregular_overflow);
    }
    if placed.others_overflow > 0 {
        f.add_count("others_overflow", placed.others_overflow);
    }
    tm.rules_s = t.elapsed().as_secs_f64();
    progress.inc(1);

    let t = Instant::now();
    progress.set_message("gaps");
    let min_gap = r.min_gap_um * 1000.0 / dbu_nm;
    let offsets = drc::spacing::neighbour_offsets(pitch as f64, shapes.max_reach, min_gap);
    let exact = match opts.neighbour {
        NeighbourSearch::Lattice => {
            drc::spacing::lattice(&posts, min_gap, opts.max_irregular_pairs, u, &mut f)
        }
        NeighbourSearch::RTree => {
            drc::spacing::rtree(&posts, min_gap, opts.max_irregular_pairs, u, &mut f)
        }
    };
    tm.gaps_s = t.elapsed().as_secs_f64();
    progress.inc(1);

    let t = Instant::now();
    progress.set_message("aperture");
    let ap_path = inputs.dir.join(APERTURE_GDS);
    let ap_lib = read_gds(&ap_path, opts, dbu_nm)?;
    let ap_h = Hierarchy::new(&ap_lib, None, &opts.mask.walk)
        .map_err(|e| gds_read::gds_error(&ap_path, e))?;
    crate::mask::read::check_other_count(&ap_path, ap_h.flat_polygons(), &opts.mask)?;
    let (ap_polys, ap_overflow) = crate::mask::read::all_polygons(&ap_h, &opts.mask);
    if ap_overflow > 0 {
        return Err(Error::input(
            &ap_path,
            "polygons",
            format!(
                "{} polygons, of which only {} (MaskOptions::max_other_polygons, max_other_vertices) can be checked; a film cut into this many pieces is not checked rather than half-checked",
                ap_h.flat_polygons(),
                ap_polys.len()
            ),
        ));
    }
    let mirror_x = crate::straylight::face::mirror_x(pdk);
    let film_l = layer_of(pdk, "aperture")?;
    let film: Vec<&OtherPoly> = ap_polys.iter().filter(|p| p.layer == film_l).collect();
    let fit = drc::aperture::run(
        &film,
        &drc::aperture::ApertureRules {
            diameter_um: inputs.aperture_diameter_um,
            diameter_tol_um: opts.aperture_diameter_tol_um,
            centre_tol_um: opts.aperture_centre_tol_um,
            rays: opts.aperture_rays,
            mirror_x,
            dbu_um,
        },
        &mut f,
    );
    let front: Vec<&OtherPoly> = placed
        .others
        .iter()
        .filter(|p| p.layer == marks_l)
        .collect();
    let back: Vec<&OtherPoly> = ap_polys.iter().filter(|p| p.layer == marks_l).collect();
    let m = &pdk.rules.marks;
    let vr = drc::vernier::VernierRules {
        bars: m.vernier_bars,
        pitch_um: m.vernier_pitch_um,
        step_um: m.vernier_step_um,
        bar_um: m.vernier_bar_um,
        tol_um: opts.mark_tol_um,
    };
    // The alignment marks are the marks layer's polygons that are not vernier bars (the
    // verniers are checked on their own).
    let not_bar = |v: &Vec<&OtherPoly>| -> Vec<usize> {
        (0..v.len())
            .filter(|&k| m.vernier_bars == 0 || drc::vernier::bar(v[k], dbu_um, &vr).is_none())
            .collect()
    };
    let (front_marks, back_marks): (Vec<&OtherPoly>, Vec<&OtherPoly>) = (
        not_bar(&front).into_iter().map(|k| front[k]).collect(),
        not_bar(&back).into_iter().map(|k| back[k]).collect(),
    );
    let marks = drc::marks::run(
        &front_marks,
        &back_marks,
        mirror_x,
        dbu_um,
        opts.mark_cluster_um,
        opts.mark_tol_um,
        &mut f,
    );
    let verniers = (m.vernier_bars > 0)
        .then(|| drc::vernier::run(&front, &back, mirror_x, dbu_um, &vr, &mut f));
    unknown_layers(&ap_polys, &known, "aperture face: ", u, &mut f);
    let face = crate::straylight::face(pdk, &ap_polys, mirror_x, &opts.stray)?;
    tm.aperture_s = t.elapsed().as_secs_f64();
    progress.inc(1);

    let t = Instant::now();
    progress.set_message("phase error");
    let design_path = inputs.dir.join(DESIGN_JSON);
    let (phase, stray) = if design_path.exists() {
        let (d, wavelength_um) =
            DesignFile::load_checked(&design_path, inputs.metasurface_diameter_um / 2.0, None)?;
        if let Some(owner) = &inputs.owner {
            d.check_owner(&design_path, owner)?;
        }
        let incidence = (inputs.use_local_angle && !d.local_incidence.is_empty()).then_some(&d);
        let mut report = phase_error::run(
            &posts,
            &phase_error::PhaseInputs {
                phase: &d.phase,
                library: &pdk.library,
                wavelength_um,
                radius_um: inputs.metasurface_diameter_um / 2.0,
                dbu_um,
                incidence,
            },
            &phase_error::PhaseGrid {
                map_pixels: opts.map_pixels,
                histogram_bins: opts.histogram_bins,
                radial_bins: opts.radial_bins,
            },
        );
        report.pdk = Some(pdk.record());
        let ts = Instant::now();
        // A hand-made design.json without the air gap (the design stage always writes it)
        // has no stack to trace: the clear areas are then not traced.
        let stray = match (&inputs.stack, d.air_gap_um) {
            (Some(spec), Some(air_gap_um)) => {
                let stack = spec.stack(&d.phase, wavelength_um, air_gap_um)?;
                let s = &spec.system;
                Some(crate::straylight::analyse(
                    &face,
                    &stack,
                    s.optics.half_fov_deg,
                    s.sensor.active_area_um,
                    std::f64::consts::PI * (s.aperture.diameter_um / 2.0).powi(2),
                    &opts.stray,
                ))
            }
            _ => None,
        };
        tm.stray_s = ts.elapsed().as_secs_f64();
        // No post with a library phase: nothing to measure, and no NaN statistics either.
        ((report.posts > 0).then_some(report), stray)
    } else {
        (None, None)
    };
    let phase_note = match &phase {
        Some(_) => String::new(),
        None if design_path.exists() => {
            "no post on the lattice matches a library post: no phase error to measure".into()
        }
        None => "no `design.json` beside the masks: no phase report".into(),
    };
    tm.phase_s = t.elapsed().as_secs_f64();
    progress.inc(1);

    f.finish();
    let shape_entries =
        report::shape_entries(&posts, &shapes, &names, &pdk.library, &drawn_nm, dbu_nm);
    let (violations, warnings) = drc::entries(&f);
    let pass = violations.iter().all(|e| e.count == 0);
    let drc = drc::DrcReport {
        pdk: pdk.record(),
        posts_checked: placed.posts,
        violations,
        warnings,
        max_examples_per_rule: opts.max_examples,
        pass,
        neighbour_search: format!("{:?}", opts.neighbour),
        exact_pair_checks: exact,
        neighbour_offsets: offsets,
        aperture: fit,
        marks,
        verniers,
        shapes: shape_entries,
        limits: serde_json::json!({
            "min_feature_um": r.min_feature_um,
            "min_gap_um": r.min_gap_um,
            "max_aspect_ratio": r.max_aspect_ratio,
            "post_height_um": pdk.library.cell.post_height_um,
            "pitch_um": pdk.library.cell.pitch_um,
            "metasurface_radius_um": inputs.metasurface_diameter_um / 2.0,
            "aperture_diameter_um": inputs.aperture_diameter_um,
            "library_match_tol_nm": opts.mask.library_match_tol_nm,
            "lattice_tol_nm": opts.mask.lattice_tol_nm,
            "aperture_diameter_tol_um": opts.aperture_diameter_tol_um,
            "aperture_centre_tol_um": opts.aperture_centre_tol_um,
            "mark_tol_um": opts.mark_tol_um,
            "dbu_nm": dbu_nm,
        }),
    };
    tm.total_s = t0.elapsed().as_secs_f64();
    Ok(Checked {
        drc,
        phase,
        phase_note,
        stray,
        timings: tm,
    })
}

/// The stage: check, write the reports and figures, and return the outcome. A failed rule is
/// not an error here: the caller decides (the CLI exits 3 through [`Error::CheckFailed`]).
pub fn run(
    inputs: &VerifyInputs,
    opts: &VerifyOptions,
    progress: &Progress,
) -> Result<VerifyOutcome> {
    let c = check(inputs, opts, progress)?;
    let t = Instant::now();
    progress.set_message("reports");
    let files = report::write(&inputs.dir, &c)?;
    let mut timings = c.timings;
    timings.reports_s = t.elapsed().as_secs_f64();
    progress.inc(1);
    Ok(VerifyOutcome {
        drc: c.drc,
        phase: c.phase,
        phase_note: c.phase_note,
        timings,
        files,
    })
}
