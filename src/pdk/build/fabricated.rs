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

/// The post layer as fabricated under a global bias: the RCWA part of [`fabricated`], which
/// does not depend on the cover (the cover enters through the film the layer is composed
/// with). [`assemble`] turns it into a library at any cover without another solve.
#[derive(Clone)]
pub struct FabricatedLayer {
    /// Etched minus drawn diameter (nm).
    pub bias_nm: f64,
    /// The nominal axis's wavelengths it is tabulated at ([`bracketing_wavelengths`]).
    pub wavelengths_um: Vec<f64>,
    pub layer: LayerRaw,
}

impl FabricatedLayer {
    /// The layer at `(1 - f) a + f b`, entry by entry (complex linear in the bias: the
    /// Monte Carlo's interpolation between tabulated biases; `a` and `b` on one axis).
    pub fn lerp(a: &FabricatedLayer, b: &FabricatedLayer, f: f64) -> FabricatedLayer {
        let mix = |x: &tables::Raw, y: &tables::Raw| -> tables::Raw {
            x.iter()
                .zip(y)
                .map(|(xp, yp)| {
                    xp.iter()
                        .zip(yp)
                        .map(|(xw, yw)| {
                            xw.iter()
                                .zip(yw)
                                .map(|(u, v)| *u * (1.0 - f) + *v * f)
                                .collect()
                        })
                        .collect()
                })
                .collect()
        };
        FabricatedLayer {
            bias_nm: (1.0 - f) * a.bias_nm + f * b.bias_nm,
            wavelengths_um: a.wavelengths_um.clone(),
            layer: LayerRaw {
                t_te: mix(&a.layer.t_te, &b.layer.t_te),
                t_tm: mix(&a.layer.t_tm, &b.layer.t_tm),
                r_te: mix(&a.layer.r_te, &b.layer.r_te),
                r_tm: mix(&a.layer.r_tm, &b.layer.r_tm),
            },
        }
    }
}

fn check_cover(cover: f64) -> Result<()> {
    if !(cover.is_finite() && (0.0..=5.0).contains(&cover)) {
        return Err(Error::input(
            "process",
            "cover_above_posts_um",
            format!("{cover} is out of range (allowed: 0 to 5 um)"),
        ));
    }
    Ok(())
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
    check_cover(cover)?;
    let layer = fabricated_layer(nominal, post.clone(), e.bias_nm, wavelengths_um, progress)?;
    let rot = nominal_reference(nominal, post.clone())?;
    progress.inc(1);
    assemble(nominal, post, &layer, cover, rot)
}

/// The post layer of `nominal`'s posts `bias_nm` wider than drawn, solved by RCWA at every
/// entry's converged harmonic count (see the module docs).
pub fn fabricated_layer(
    nominal: &Library,
    post: Material,
    bias_nm: f64,
    wavelengths_um: &[f64],
    progress: &Progress,
) -> Result<FabricatedLayer> {
    if !(bias_nm.is_finite() && bias_nm.abs() <= 50.0) {
        return Err(Error::input(
            "process",
            "bias_nm",
            format!("{bias_nm} is out of range (allowed: -50 to 50 nm)"),
        ));
    }
    if nominal.layer.is_none() {
        return Err(Error::input(
            "process",
            "library",
            "the library has no post-layer tables (allowed: a library built by `metafab pdk build` with them)",
        ));
    }
    let model = CellModel::reference(&nominal.cell.post_material, post, nominal_cover_um(nominal));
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
    let ds: Vec<f64> = drawn.iter().map(|d| d + 1e-3 * bias_nm).collect();
    if let Some(d) = ds.iter().find(|&&d| d <= 0.0 || d >= nominal.cell.pitch_um) {
        return Err(Error::input(
            "process",
            "bias_nm",
            format!(
                "{bias_nm} nm makes a post {:.1} nm wide (allowed: 0 to the pitch)",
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
    Ok(FabricatedLayer {
        bias_nm,
        wavelengths_um: wls,
        layer,
    })
}

/// The nominal phase reference as a rotation: post 0 as drawn, the nominal cover, design
/// wavelength, normal incidence, at its own harmonic count (one solve).
pub fn nominal_reference(nominal: &Library, post: Material) -> Result<c64> {
    let nominal_model =
        CellModel::reference(&nominal.cell.post_material, post, nominal_cover_um(nominal));
    let n0 = nominal
        .convergence
        .as_ref()
        .and_then(|c| {
            let iw = nominal
                .table
                .wavelengths_um
                .iter()
                .position(|&a| (a - nominal.design_wavelength_um).abs() < 1e-12)?;
            Some(c.harmonics[0][iw][0])
        })
        .unwrap_or(nominal.harmonics);
    let plan = nominal_model.layer_plan(
        nominal.design_wavelength_um,
        0.0,
        RcwaOptions {
            harmonics: n0,
            factorisation: Factorisation::NormalVector,
        },
    )?;
    let r0 = plan.solve(Pattern::Disc {
        diameter_um: nominal.posts[0].diameter_um,
    })?;
    let film0 = tables::film(&nominal_model, nominal.design_wavelength_um)?;
    let reference = tables::compose(
        &film0,
        r0.te.t0_tangential,
        0.0,
        r0.te.r0_exit_tangential,
        0.0,
        false,
    );
    Ok(c64::from_polar(1.0, -reference.arg()))
}

/// The library of `layer` composed with `cover` um of SiO2 above the posts, phases rotated by
/// `rot` ([`nominal_reference`]): no RCWA, the film is composed analytically.
pub fn assemble(
    nominal: &Library,
    post: Material,
    layer: &FabricatedLayer,
    cover: f64,
    rot: c64,
) -> Result<Library> {
    check_cover(cover)?;
    let model = CellModel::reference(&nominal.cell.post_material, post, cover);
    let wls = layer.wavelengths_um.clone();
    let angles = nominal.table.angles_deg.clone();
    let np = nominal.posts.len();
    let iw_design = wls
        .iter()
        .position(|&w| (w - nominal.design_wavelength_um).abs() < 1e-12)
        .expect("inserted");
    let films: Vec<_> = wls
        .iter()
        .map(|&w| tables::film(&model, w))
        .collect::<Result<_>>()?;
    let order: Vec<usize> = (0..np).collect();
    let put = |t: &tables::Raw, r: c64| tables::file_table(t, r, &order);
    let layer_raw = &layer.layer;
    let tables::RawTables { te, tm } = tables::compose_layer(layer_raw, &films, &angles);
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
            nominal.material_source, layer.bias_nm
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
            t_te: put(&layer_raw.t_te, rot),
            t_tm: put(&layer_raw.t_tm, rot),
            r_te: put(&layer_raw.r_te, one),
            r_tm: put(&layer_raw.r_tm, one),
        }),
        convergence: None,
    })
}
