//! `metafab pdk build`: sweep the post diameter at the design wavelength, choose the posts,
//! tabulate their complex zero-order transmission against wavelength and angle, and assemble
//! the [`Library`]. Deterministic: the same inputs give the same bytes (no timing, fixed order).

pub mod accuracy;
pub mod cell;
pub mod convergence;
pub mod cover;
pub mod fabricated;
pub mod materials;
pub mod outputs;
pub mod plots;
pub mod refine;
pub mod select;
pub mod sweep;
pub mod tables;

use super::{Library, PostEntry, ResponseTable, Rules, LIBRARY_SCHEMA_VERSION};
use crate::error::Result;
use crate::progress::Progress;
use crate::rcwa::{Factorisation, RcwaOptions};
use cell::CellModel;
use faer::c64;
use select::Chosen;
use std::path::Path;
use sweep::SweepPoint;

/// Harmonic count of the committed libraries (see `reports/rcwa_convergence.md`: the phase of
/// every tested post changes by < 0.02 rad from N = 5 to the N = 11 reference).
pub const LIBRARY_HARMONICS: usize = 5;

/// The harmonic counts each table entry may climb to above [`LIBRARY_HARMONICS`] (see
/// [`refine`]): measured on the committed si_lowloss library, N = 5 against N = 7 leaves 603 of
/// 840 entries within 0.02 rad and 0.01 in T at six wavelengths (`reports/pdk/si_lowloss/`).
pub const LIBRARY_REFINE: [usize; 2] = [7, 9];

/// Options of a build.
#[derive(Debug, Clone, PartialEq)]
pub struct BuildOptions {
    /// Post material key (see [`materials::MATERIALS`]).
    pub material: String,
    pub harmonics: usize,
    /// Higher counts each table entry climbs until two successive counts agree (see
    /// [`refine`]); empty: every entry at `harmonics`.
    pub refine: Vec<usize>,
    pub design_wavelength_um: f64,
    /// Diameter sweep step (nm, integer).
    pub step_nm: u32,
    /// Fabrication error assumed by the selection (nm, a multiple of the step).
    pub fab_error_nm: u32,
    pub n_posts: usize,
    /// Table wavelengths (um), ascending; the design wavelength is inserted if missing.
    pub wavelengths_um: Vec<f64>,
    /// Table angles in the substrate (deg), ascending from 0.
    pub angles_deg: Vec<f64>,
    /// Choose the posts at normal incidence only, ignoring `pdk/rules.toml [selection]` (the
    /// rule before the angle weighting; for comparisons).
    pub normal_only: bool,
    /// Wavelengths (um) at which the whole stack is also solved, to check the composition of
    /// the post layer with the cover film.
    pub check_wavelengths_um: Vec<f64>,
}

impl Default for BuildOptions {
    fn default() -> Self {
        BuildOptions {
            material: "si_lowloss".into(),
            harmonics: LIBRARY_HARMONICS,
            refine: LIBRARY_REFINE.to_vec(),
            design_wavelength_um: 0.532,
            step_nm: 1,
            fab_error_nm: 2,
            n_posts: 7,
            wavelengths_um: (40..=70).map(|i| i as f64 * 0.01).collect(),
            angles_deg: (0..=9).map(|i| i as f64 * 5.0).collect(),
            normal_only: false,
            check_wavelengths_um: vec![0.40, 0.45, 0.532, 0.65],
        }
    }
}

/// Everything a build produces: the library plus the data behind its figures.
#[derive(Debug, Clone)]
pub struct Built {
    pub library: Library,
    pub sweep: Vec<SweepPoint>,
    pub chosen: Vec<Chosen>,
    pub phi0_rad: f64,
    /// Mean zero-order transmission of the posts at the design wavelength, normal incidence.
    pub mean_transmission: f64,
    /// Number of RCWA solves.
    pub solves: usize,
    /// The sweep at every table angle (composed, leaving at normal).
    pub angle_sweep: sweep::AngleSweep,
    /// The selection weights used (one per table angle).
    pub weights: Vec<f64>,
    /// Composition against the whole stack: `[wavelength index in check][post][angle]`
    /// (TE, TM) of (|phase difference| rad, |T difference|), at `check_wavelengths_um`.
    pub check_wavelengths_um: Vec<f64>,
    pub composition: Vec<Vec<Vec<[[f64; 2]; 2]>>>,
    /// Mean transmission against the cover thickness (see [`cover`]).
    pub cover: Vec<cover::CoverPoint>,
}

/// Build the library for `options`, reading rules and materials from `pdk_dir`.
pub fn build(pdk_dir: &Path, options: &BuildOptions, progress: &Progress) -> Result<Built> {
    let rules = Rules::load(pdk_dir.join("rules.toml"))?;
    let (choice, post) = materials::load(&options.material, &pdk_dir.join("materials"))?;
    let stack = rules.stack.as_ref().ok_or_else(|| {
        crate::error::Error::input(
            pdk_dir.join("rules.toml"),
            "stack.cover_above_posts_um",
            "missing (allowed: the SiO2 thickness above the posts, um, >= 0): `pdk build` needs the stack",
        )
    })?;
    let h = stack.cover_above_posts_um;
    if !(h.is_finite() && (0.0..=5.0).contains(&h)) {
        return Err(crate::error::Error::input(
            pdk_dir.join("rules.toml"),
            "stack.cover_above_posts_um",
            format!("{h} is out of range (allowed: 0 to 5 um)"),
        ));
    }
    let model = CellModel::reference(choice.key, post, h);
    let weights: Vec<f64> = match (&rules.selection, options.normal_only) {
        (Some(sel), false) => sel
            .weights_on(&options.angles_deg)
            .map_err(|m| crate::error::Error::input(pdk_dir.join("rules.toml"), "selection", m))?,
        _ => {
            let mut w = vec![0.0; options.angles_deg.len()];
            w[0] = 1.0;
            w
        }
    };
    let rcwa = RcwaOptions {
        harmonics: options.harmonics,
        factorisation: Factorisation::NormalVector,
    };
    // Check the whole wavelength range before any solve.
    let mut wavelengths = options.wavelengths_um.clone();
    if !wavelengths
        .iter()
        .any(|&w| (w - options.design_wavelength_um).abs() < 1e-12)
    {
        wavelengths.push(options.design_wavelength_um);
    }
    wavelengths.sort_by(f64::total_cmp);
    for &w in &wavelengths {
        model.media(w)?;
    }
    let pitch_nm = (model.cell.pitch_um * 1000.0).round() as u32;
    let min_nm = drawable_min_diameter_nm(&rules)?;
    let max_nm = pitch_nm - (rules.rules.min_gap_um * 1000.0).round() as u32;
    let fab = options.fab_error_nm;
    let diam = sweep::diameters_um(
        min_nm - fab,
        (max_nm + fab).min(pitch_nm - 1),
        options.step_nm,
    );
    let checks: Vec<f64> = options
        .check_wavelengths_um
        .iter()
        .copied()
        .filter(|w| wavelengths.iter().any(|v| (v - w).abs() < 1e-12))
        .collect();
    let n_angles = options.angles_deg.len();
    let n_sweep = diam.len() * n_angles;
    let n_table = options.n_posts * (wavelengths.len() + checks.len()) * n_angles;
    progress.set_len((n_sweep + n_table) as u64);
    progress.set_message(&format!("{} sweep", choice.key));
    let (sw, angle_sweep) = sweep::sweep(
        &model,
        options.design_wavelength_um,
        &diam,
        &options.angles_deg,
        rcwa,
        progress,
    )?;
    let sel_bounds = (
        min_nm as f64 * 1e-3,
        max_nm as f64 * 1e-3,
        (fab / options.step_nm.max(1)) as usize,
        options.step_nm as f64,
    );
    let (phi0, chosen) = select::select(
        &sw,
        &angle_sweep,
        &weights,
        options.n_posts,
        sel_bounds.0,
        sel_bounds.1,
        sel_bounds.2,
        sel_bounds.3,
    )?;
    let cover = cover::sweep(
        &cover::CoverInputs {
            model: &model,
            wavelength_um: options.design_wavelength_um,
            sweep: &sw,
            angles: &angle_sweep,
            weights: &weights,
            fixed: chosen.iter().map(|c| c.index).collect(),
            selection: sel_bounds,
        },
        &(0..=75).map(|i| i as f64 * 0.02).collect::<Vec<_>>(),
    )?;
    progress.set_message(&format!("{} tables", choice.key));
    let ds: Vec<f64> = chosen.iter().map(|c| c.diameter_um).collect();
    let base = tables::tabulate_layer(
        &model,
        &ds,
        &wavelengths,
        &options.angles_deg,
        rcwa,
        progress,
    )?;
    // The uniform array's response: the layer composed with the film, leaving at the
    // incident direction.
    let films: Vec<_> = wavelengths
        .iter()
        .map(|&w| tables::film(&model, w))
        .collect::<Result<_>>()?;
    let composed_of =
        |layer: &tables::LayerRaw| tables::compose_layer(layer, &films, &options.angles_deg);
    // The composition is checked at the base count, where the whole stack is solved too.
    let raw_base = composed_of(&base);
    let (layer, convergence) = refine::climb(
        &model,
        &ds,
        &wavelengths,
        &options.angles_deg,
        base,
        options.harmonics,
        &options.refine,
        progress,
    )?;
    let raw = composed_of(&layer);
    let iw = wavelengths
        .iter()
        .position(|&w| (w - options.design_wavelength_um).abs() < 1e-12)
        .expect("inserted");
    let reference = raw.te[0][iw][0];
    let rot = c64::from_polar(1.0, -reference.arg());
    // The check: the whole stack at a few wavelengths against the composition.
    progress.set_message(&format!("{} stack check", choice.key));
    let full = tables::tabulate(&model, &ds, &checks, &options.angles_deg, rcwa, progress)?;
    let composition: Vec<Vec<Vec<[[f64; 2]; 2]>>> = checks
        .iter()
        .enumerate()
        .map(|(ci, &cw)| {
            let w = wavelengths
                .iter()
                .position(|&v| (v - cw).abs() < 1e-12)
                .expect("filtered");
            (0..ds.len())
                .map(|p| {
                    (0..n_angles)
                        .map(|a| {
                            let d = refine::difference;
                            [
                                d(raw_base.te[p][w][a], full.te[p][ci][a]),
                                d(raw_base.tm[p][w][a], full.tm[p][ci][a]),
                            ]
                        })
                        .collect()
                })
                .collect()
        })
        .collect();
    let posts: Vec<PostEntry> = chosen
        .iter()
        .enumerate()
        .map(|(p, c)| {
            let a = raw.te[p][iw][0] * rot;
            PostEntry {
                diameter_um: c.diameter_um,
                phase_rad: {
                    let tau = 2.0 * std::f64::consts::PI;
                    let ph = a.arg().rem_euclid(tau);
                    if ph < 1e-12 || ph > tau - 1e-12 {
                        0.0
                    } else {
                        ph
                    }
                },
                transmission: a.norm_sqr(),
                dphase_dd_rad_per_nm: c.dphase_dd_rad_per_nm,
            }
        })
        .collect();
    // Order by phase relative to post 0 (the smallest post): phase_rad ascending.
    let mut order: Vec<usize> = (0..posts.len()).collect();
    order.sort_by(|&a, &b| {
        let key = |i: usize| if i == 0 { -1.0 } else { posts[i].phase_rad };
        key(a).total_cmp(&key(b))
    });
    // A raw table as the file holds it: rotated by `r`, `[re, im]`, posts in `order`.
    let put = |t: &tables::Raw, r: c64| tables::file_table(t, r, &order);
    let one = c64::new(1.0, 0.0);
    // t is referenced like the table; r is the layer's own reflection, unrotated.
    let layer_tables = super::LayerTables {
        t_te: put(&layer.t_te, rot),
        t_tm: put(&layer.t_tm, rot),
        r_te: put(&layer.r_te, one),
        r_tm: put(&layer.r_tm, one),
    };
    let library = Library {
        schema_version: LIBRARY_SCHEMA_VERSION,
        material: choice.key.to_string(),
        material_source: format!("{}; {}", choice.source, materials::SILICA_SOURCE),
        cell: model.cell.clone(),
        design_wavelength_um: options.design_wavelength_um,
        harmonics: options.harmonics,
        posts: order.iter().map(|&i| posts[i].clone()).collect(),
        table: ResponseTable {
            wavelengths_um: wavelengths.clone(),
            angles_deg: options.angles_deg.clone(),
            te: put(&raw.te, rot),
            tm: put(&raw.tm, rot),
        },
        layer: Some(layer_tables),
        convergence: (!options.refine.is_empty()).then(|| crate::pdk::TableConvergence {
            harmonics: order
                .iter()
                .map(|&i| convergence.harmonics[i].clone())
                .collect(),
            cauchy: order
                .iter()
                .map(|&i| convergence.cauchy[i].clone())
                .collect(),
            ..convergence.clone()
        }),
    };
    let chosen: Vec<Chosen> = order.iter().map(|&i| chosen[i].clone()).collect();
    let mean_transmission =
        library.posts.iter().map(|p| p.transmission).sum::<f64>() / library.posts.len() as f64;
    progress.finish();
    Ok(Built {
        library,
        sweep: sw,
        chosen,
        phi0_rad: phi0,
        mean_transmission,
        solves: n_sweep
            + n_table
            + convergence
                .harmonics
                .iter()
                .flatten()
                .flatten()
                .map(|n| options.refine.iter().filter(|&&r| r <= *n).count())
                .sum::<usize>(),
        angle_sweep,
        weights,
        check_wavelengths_um: checks,
        composition: composition
            .into_iter()
            .map(|w| order.iter().map(|&i| w[i].clone()).collect())
            .collect(),
        cover,
    })
}

/// Differences between two libraries beyond `tol` (absolute, on every number), as lines.
pub fn compare(a: &Library, b: &Library, tol: f64) -> Vec<String> {
    let mut out = Vec::new();
    // serde_json's default float parser may be one ulp off: the cell's lengths to 1e-12.
    let near = |x: f64, y: f64| (x - y).abs() <= 1e-12;
    let same_cover = match (a.cell.cover_above_posts_um, b.cell.cover_above_posts_um) {
        (Some(x), Some(y)) => near(x, y),
        (None, None) => true,
        _ => false,
    };
    let same_cell = near(a.cell.pitch_um, b.cell.pitch_um)
        && near(a.cell.post_height_um, b.cell.post_height_um)
        && near(a.cell.cover_thickness_um, b.cell.cover_thickness_um)
        && same_cover
        && a.cell.post_material == b.cell.post_material
        && a.cell.substrate_material == b.cell.substrate_material
        && a.cell.cover_material == b.cell.cover_material
        && a.cell.exit_medium == b.cell.exit_medium;
    if a.material != b.material || !same_cell || a.harmonics != b.harmonics {
        out.push("material, cell or harmonic count differ".to_string());
    }
    type Counts<'a> = (&'a Vec<usize>, &'a Vec<Vec<Vec<usize>>>);
    fn counts(l: &Library) -> Option<Counts<'_>> {
        l.convergence.as_ref().map(|c| (&c.ladder, &c.harmonics))
    }
    if counts(a) != counts(b) {
        out.push("the per-entry harmonic counts differ".to_string());
    }
    if a.layer.is_some() != b.layer.is_some() {
        out.push("one library has post-layer tables, the other not".to_string());
    }
    if a.posts.len() != b.posts.len() {
        out.push(format!("{} vs {} posts", a.posts.len(), b.posts.len()));
        return out;
    }
    for (i, (p, q)) in a.posts.iter().zip(&b.posts).enumerate() {
        if (p.diameter_um - q.diameter_um).abs() > 1e-9 {
            out.push(format!(
                "posts[{i}].diameter_um {} vs {}",
                p.diameter_um, q.diameter_um
            ));
        }
        let dp = select::wrap(p.phase_rad - q.phase_rad).abs();
        if dp > tol || (p.transmission - q.transmission).abs() > tol {
            out.push(format!("posts[{i}] phase/transmission differ by {dp:.3e}"));
        }
    }
    let (ta, tb) = (&a.table, &b.table);
    // serde_json's default float parser may be one ulp off: compare axes with a tolerance.
    let same = |x: &[f64], y: &[f64]| {
        x.len() == y.len() && x.iter().zip(y).all(|(u, v)| (u - v).abs() <= 1e-12)
    };
    if !same(&ta.wavelengths_um, &tb.wavelengths_um) || !same(&ta.angles_deg, &tb.angles_deg) {
        out.push("table axes differ".to_string());
        return out;
    }
    let mut worst = 0.0f64;
    let mut pairs = vec![(&ta.te, &tb.te), (&ta.tm, &tb.tm)];
    if let (Some(la), Some(lb)) = (&a.layer, &b.layer) {
        pairs.extend([
            (&la.t_te, &lb.t_te),
            (&la.t_tm, &lb.t_tm),
            (&la.r_te, &lb.r_te),
            (&la.r_tm, &lb.r_tm),
        ]);
    }
    for (x, y) in pairs {
        for (pw, qw) in x.iter().zip(y.iter()) {
            for (pa, qa) in pw.iter().zip(qw.iter()) {
                for (u, v) in pa.iter().zip(qa.iter()) {
                    worst = worst.max((u[0] - v[0]).abs()).max((u[1] - v[1]).abs());
                }
            }
        }
    }
    if worst > tol {
        out.push(format!(
            "table entries differ by up to {worst:.3e} (tolerance {tol:.1e})"
        ));
    }
    out
}

/// The smallest diameter (whole nm) whose post, drawn as layout draws it (area-equivalent
/// `post_vertices`-gon snapped to the database grid), has a width of at least
/// `rules.min_feature_um` as the verifier measures it (projection metric). A polygon is narrower
/// than its area-equivalent circle: a 60 nm 32-gon is 58.8 nm wide facing edge to facing edge,
/// so selecting 60 nm posts would build a library whose own masks fail DRC.
pub fn drawable_min_diameter_nm(rules: &Rules) -> Result<u32> {
    let min_feature_nm = rules.rules.min_feature_um * 1000.0;
    let dbu_nm = rules.dbu_nm as f64;
    let start = min_feature_nm.ceil() as u32;
    for d_nm in start..start + 50 {
        let poly =
            crate::mask::post_polygon::PostPolygon::new(d_nm as f64 / dbu_nm, rules.post_vertices)?;
        let verts: Vec<(f64, f64)> = poly
            .vertices
            .iter()
            .map(|&(x, y)| (x as f64 * dbu_nm, y as f64 * dbu_nm))
            .collect();
        if crate::mask::geometry::min_width(&verts) >= min_feature_nm - 1e-9 {
            return Ok(d_nm);
        }
    }
    Err(crate::error::Error::numerical(
        "pdk",
        format!(
            "no diameter within 50 nm of min_feature_um = {} draws wide enough",
            rules.rules.min_feature_um
        ),
    ))
}

#[cfg(test)]
mod drawable_tests {
    use super::*;

    /// Regression: the committed rules' smallest post must be drawable at min_feature width.
    #[test]
    fn smallest_post_is_wide_enough_as_drawn() {
        let rules = Rules::load(concat!(env!("CARGO_MANIFEST_DIR"), "/pdk/rules.toml")).unwrap();
        let d = drawable_min_diameter_nm(&rules).unwrap();
        assert!(d > 60 && d <= 64, "{d}");
        let width = |d: u32| {
            let p =
                crate::mask::post_polygon::PostPolygon::new(d as f64, rules.post_vertices).unwrap();
            let v: Vec<(f64, f64)> = p
                .vertices
                .iter()
                .map(|&(x, y)| (x as f64, y as f64))
                .collect();
            crate::mask::geometry::min_width(&v)
        };
        assert!(width(d) >= 60.0 && width(d - 1) < 60.0);
    }
}
