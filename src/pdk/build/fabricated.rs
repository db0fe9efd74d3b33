//! The library as the process makes it: the committed posts after a global diameter bias
//! (the etched post is `bias_nm` wider than drawn) and with another cover thickness above
//! the posts, solved by the same RCWA as the build, so a back-simulation of the masks sees
//! the response the fabricated wafer has rather than the one designed.
//!
//! The result is a [`Library`] with the nominal posts' *drawn* diameters (so the masks still
//! match it post for post) and the fabricated response in its tables:
//!
//! * every entry is solved at the harmonic count the nominal library converged it at (its
//!   `convergence.harmonics`, else the library's count), so a zero error model reproduces the
//!   nominal tables to the solver's rounding (1e-12 measured, 1e-9 tested);
//! * the wavelength axis is the nominal one's points that bracket the wavelengths asked for
//!   (and the design wavelength), so interpolating the result at those wavelengths is the
//!   same bilinear rule as the nominal library's;
//! * the phase reference is the nominal one (post 0 as drawn, nominal cover, design
//!   wavelength, normal incidence, one extra solve), so a phase change of a post is a change
//!   of its phase in the tables;
//! * the cover enters only through the film the layer is composed with (`pdk::exit`): the
//!   post layer's own tables do not depend on it.

use super::cell::CellModel;
use super::tables::{self, LayerRaw};
use crate::error::{Error, Result};
use crate::material::Material;
use crate::pdk::{LayerTables, Library, ResponseTable};
use crate::progress::Progress;
use crate::rcwa::{Factorisation, Pattern, RcwaOptions};
use faer::c64;

/// The process error applied to every post.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProcessError {
    /// Etched diameter minus drawn diameter (nm).
    pub bias_nm: f64,
    /// SiO2 above the posts' tops (um); `None`: the nominal library's.
    pub cover_above_posts_um: Option<f64>,
}

/// The nominal library's cover above the posts (um).
pub fn nominal_cover_um(l: &Library) -> f64 {
    l.cell
        .cover_above_posts_um
        .unwrap_or(l.cell.cover_thickness_um - l.cell.post_height_um)
}

/// The nominal wavelength axis's points that bracket each of `wavelengths_um`, with the
/// design wavelength; sorted, distinct. Each must lie in the table's range.
pub fn bracketing_wavelengths(l: &Library, wavelengths_um: &[f64]) -> Result<Vec<f64>> {
    let axis = &l.table.wavelengths_um;
    let (lo, hi) = l.wavelength_range_um();
    let mut out = vec![l.design_wavelength_um];
    for &w in wavelengths_um {
        if !(w.is_finite() && w >= lo - 1e-9 && w <= hi + 1e-9) {
            return Err(Error::input(
                "process",
                "wavelength",
                format!("{w} um is outside the library's tables ({lo} to {hi} um)"),
            ));
        }
        match axis.iter().position(|&a| (a - w).abs() < 1e-12) {
            Some(i) => out.push(axis[i]),
            None => {
                let i = axis.iter().rposition(|&a| a < w).unwrap_or(0);
                out.push(axis[i]);
                out.push(axis[(i + 1).min(axis.len() - 1)]);
            }
        }
    }
    out.sort_by(f64::total_cmp);
    out.dedup_by(|a, b| (*a - *b).abs() < 1e-12);
    Ok(out)
}

/// The library `nominal` as fabricated under `e`, tabulated at the nominal wavelengths that
/// bracket `wavelengths_um` (see the module docs). `post` is the post material the nominal
/// library was built from (`materials::load` of its `material`).
pub fn fabricated(
    nominal: &Library,
    post: Material,
    e: &ProcessError,
    wavelengths_um: &[f64],
    progress: &Progress,
) -> Result<Library> {
    let cover = e
        .cover_above_posts_um
        .unwrap_or_else(|| nominal_cover_um(nominal));
    if !(cover.is_finite() && (0.0..=5.0).contains(&cover)) {
        return Err(Error::input(
            "process",
            "cover_above_posts_um",
            format!("{cover} is out of range (allowed: 0 to 5 um)"),
        ));
    }
    if !(e.bias_nm.is_finite() && e.bias_nm.abs() <= 50.0) {
        return Err(Error::input(
            "process",
            "bias_nm",
            format!("{} is out of range (allowed: -50 to 50 nm)", e.bias_nm),
        ));
    }
    if nominal.layer.is_none() {
        return Err(Error::input(
            "process",
            "library",
            "the library has no post-layer tables (allowed: a library built by `metafab pdk build` with them)",
        ));
    }
    let model = CellModel::reference(&nominal.cell.post_material, post.clone(), cover);
    let nominal_model =
        CellModel::reference(&nominal.cell.post_material, post, nominal_cover_um(nominal));
    if (model.cell.pitch_um - nominal.cell.pitch_um).abs() > 1e-12
        || (model.cell.post_height_um - nominal.cell.post_height_um).abs() > 1e-12
    {
        return Err(Error::input(
            "process",
            "library",
            format!(
                "the library's cell (pitch {} um, height {} um) is not the PDK's reference cell (allowed: a library of this PDK)",
                nominal.cell.pitch_um, nominal.cell.post_height_um
            ),
        ));
    }
    let wls = bracketing_wavelengths(nominal, wavelengths_um)?;
    let angles = nominal.table.angles_deg.clone();
    let drawn: Vec<f64> = nominal.posts.iter().map(|p| p.diameter_um).collect();
    let ds: Vec<f64> = drawn.iter().map(|d| d + 1e-3 * e.bias_nm).collect();
    if let Some(d) = ds.iter().find(|&&d| d <= 0.0 || d >= nominal.cell.pitch_um) {
        return Err(Error::input(
            "process",
            "bias_nm",
            format!(
                "{} nm makes a post {:.1} nm wide (allowed: 0 to the pitch)",
                e.bias_nm,
                d * 1e3
            ),
        ));
    }
    // Nominal wavelength index of each tabulated wavelength.
    let iw_nominal: Vec<usize> = wls
        .iter()
        .map(|&w| {
            nominal
                .table
                .wavelengths_um
                .iter()
                .position(|&a| (a - w).abs() < 1e-12)
                .expect("on the axis")
        })
        .collect();
    let harmonics_of = |p: usize, w: usize, a: usize| -> usize {
        nominal
            .convergence
            .as_ref()
            .map_or(nominal.harmonics, |c| c.harmonics[p][iw_nominal[w]][a])
    };
    let (np, nw, na) = (ds.len(), wls.len(), angles.len());
    // (harmonic count, the (post, wavelength, angle) entries solved at it).
    type Entries = Vec<(usize, usize, usize)>;
    let mut by_count: Vec<(usize, Entries)> = Vec::new();
    for w in 0..nw {
        for a in 0..na {
            for p in 0..np {
                let n = harmonics_of(p, w, a);
                match by_count.iter_mut().find(|g| g.0 == n) {
                    Some(g) => g.1.push((p, w, a)),
                    None => by_count.push((n, vec![(p, w, a)])),
                }
            }
        }
    }
    by_count.sort_by_key(|g| g.0);
    progress.set_len((np * nw * na + 1) as u64);
    let zero = vec![vec![vec![c64::new(0.0, 0.0); na]; nw]; np];
    let mut layer = LayerRaw {
        t_te: zero.clone(),
        t_tm: zero.clone(),
        r_te: zero.clone(),
        r_tm: zero,
    };
    for (n, entries) in &by_count {
        progress.set_message(&format!("fabricated tables N = {n}"));
        let opts = RcwaOptions {
            harmonics: *n,
            factorisation: Factorisation::NormalVector,
        };
        let v = tables::solve_layer_entries(&model, &ds, &wls, &angles, entries, opts, progress)?;
        for (&(p, w, a), x) in entries.iter().zip(v) {
            layer.t_te[p][w][a] = x[0];
            layer.t_tm[p][w][a] = x[1];
            layer.r_te[p][w][a] = x[2];
            layer.r_tm[p][w][a] = x[3];
        }
    }
    // The nominal phase reference: post 0 as drawn, the nominal cover, design wavelength,
    // normal incidence, at its own count.
    let iw_design = wls
        .iter()
        .position(|&w| (w - nominal.design_wavelength_um).abs() < 1e-12)
        .expect("inserted");
    let n0 = harmonics_of(0, iw_design, 0);
    let plan = nominal_model.layer_plan(
        nominal.design_wavelength_um,
        0.0,
        RcwaOptions {
            harmonics: n0,
            factorisation: Factorisation::NormalVector,
        },
    )?;
    let r0 = plan.solve(Pattern::Disc {
        diameter_um: drawn[0],
    })?;
    progress.inc(1);
    let film0 = tables::film(&nominal_model, nominal.design_wavelength_um)?;
    let reference = tables::compose(
        &film0,
        r0.te.t0_tangential,
        0.0,
        r0.te.r0_exit_tangential,
        0.0,
        false,
    );
    let rot = c64::from_polar(1.0, -reference.arg());
    let films: Vec<_> = wls
        .iter()
        .map(|&w| tables::film(&model, w))
        .collect::<Result<_>>()?;
    let order: Vec<usize> = (0..np).collect();
    let put = |t: &tables::Raw, r: c64| tables::file_table(t, r, &order);
    let tables::RawTables { te, tm } = tables::compose_layer(&layer, &films, &angles);
    let one = c64::new(1.0, 0.0);
    let posts = nominal
        .posts
        .iter()
        .enumerate()
        .map(|(p, entry)| {
            let a = te[p][iw_design][0] * rot;
            let mut out = entry.clone();
            let tau = std::f64::consts::TAU;
            let ph = a.arg().rem_euclid(tau);
            // As the build writes it: within 1e-12 of a turn is 0.
            out.phase_rad = if ph < 1e-12 || ph > tau - 1e-12 {
                0.0
            } else {
                ph
            };
            out.transmission = a.norm_sqr();
            out
        })
        .collect();
    let mut cell = model.cell.clone();
    cell.post_material = nominal.cell.post_material.clone();
    Ok(Library {
        schema_version: nominal.schema_version,
        material: nominal.material.clone(),
        material_source: format!(
            "{}; as fabricated (pdk::build::fabricated): posts {:+} nm wider than drawn, {cover} um of SiO2 above them",
            nominal.material_source, e.bias_nm
        ),
        cell,
        design_wavelength_um: nominal.design_wavelength_um,
        harmonics: nominal.harmonics,
        posts,
        table: ResponseTable {
            wavelengths_um: wls,
            angles_deg: angles,
            te: put(&te, rot),
            tm: put(&tm, rot),
        },
        layer: Some(LayerTables {
            t_te: put(&layer.t_te, rot),
            t_tm: put(&layer.t_tm, rot),
            r_te: put(&layer.r_te, one),
            r_tm: put(&layer.r_tm, one),
        }),
        convergence: None,
    })
}
