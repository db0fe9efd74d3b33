//! The response tables: every chosen post's zero-order response against wavelength and
//! substrate incidence angle (plane of incidence x-z; TE has E along y, TM has E in the x-z
//! plane), both polarisations from one solve, in parallel over (wavelength, angle) pairs with
//! one plan per pair. [`tabulate_layer`] solves the post layer alone (what the library keeps);
//! [`tabulate`] the whole stack (the check of the composition, on a subset of wavelengths).

use super::cell::{power_amplitude, CellModel};
use crate::error::Result;
use crate::pdk::exit::{incoming, ExitFilm};
use crate::progress::Progress;
use crate::rcwa::{Pattern, RcwaOptions};
use faer::c64;
use rayon::prelude::*;

/// A complex table `[post][wavelength][angle]`.
pub type Raw = Vec<Vec<Vec<c64>>>;

/// Raw (unreferenced) power amplitudes of the whole stack, for TE and TM.
pub struct RawTables {
    pub te: Raw,
    pub tm: Raw,
}

/// The post layer's tangential transmission and back reflection, TE and TM.
#[derive(Clone)]
pub struct LayerRaw {
    pub t_te: Raw,
    pub t_tm: Raw,
    pub r_te: Raw,
    pub r_tm: Raw,
}

/// Solve every post at every (wavelength, angle) pair with `plan_of`, keeping four numbers
/// per solve.
fn solve_grid<F>(
    diameters: &[f64],
    wavelengths_um: &[f64],
    angles_deg: &[f64],
    progress: &Progress,
    solve: F,
) -> Result<Vec<Raw>>
where
    F: Fn(f64, f64, &[f64]) -> Result<Vec<[c64; 4]>> + Sync,
{
    let pairs: Vec<(usize, usize)> = (0..wavelengths_um.len())
        .flat_map(|w| (0..angles_deg.len()).map(move |a| (w, a)))
        .collect();
    let solved: Vec<Vec<[c64; 4]>> = pairs
        .par_iter()
        .map(|&(w, a)| {
            let row = solve(wavelengths_um[w], angles_deg[a], diameters)?;
            progress.inc(diameters.len() as u64);
            Ok(row)
        })
        .collect::<Result<_>>()?;
    let (nw, na) = (wavelengths_um.len(), angles_deg.len());
    let empty = vec![vec![vec![c64::new(0.0, 0.0); na]; nw]; diameters.len()];
    let mut out = vec![empty; 4];
    for (k, &(w, a)) in pairs.iter().enumerate() {
        for (p, v) in solved[k].iter().enumerate() {
            for (q, &x) in v.iter().enumerate() {
                out[q][p][w][a] = x;
            }
        }
    }
    Ok(out)
}

/// The whole stack at every wavelength and angle: power amplitudes (`|a|^2` = zero-order
/// power transmission), TE and TM.
pub fn tabulate(
    model: &CellModel,
    diameters: &[f64],
    wavelengths_um: &[f64],
    angles_deg: &[f64],
    options: RcwaOptions,
    progress: &Progress,
) -> Result<RawTables> {
    let mut v = solve_grid(
        diameters,
        wavelengths_um,
        angles_deg,
        progress,
        |w, a, ds| {
            let plan = model.plan(w, a, options)?;
            ds.iter()
                .map(|&d| {
                    let r = plan.solve(Pattern::Disc { diameter_um: d })?;
                    let z = c64::new(0.0, 0.0);
                    Ok([
                        power_amplitude(r.te.t0, r.t0_power(false)),
                        power_amplitude(r.tm.t0, r.t0_power(true)),
                        z,
                        z,
                    ])
                })
                .collect()
        },
    )?;
    v.truncate(2);
    let tm = v.pop().expect("two");
    let te = v.pop().expect("two");
    Ok(RawTables { te, tm })
}

/// The post layer alone at every wavelength and angle (tangential basis): every entry through
/// [`solve_layer_entries`].
pub fn tabulate_layer(
    model: &CellModel,
    diameters: &[f64],
    wavelengths_um: &[f64],
    angles_deg: &[f64],
    options: RcwaOptions,
    progress: &Progress,
) -> Result<LayerRaw> {
    let (np, nw, na) = (diameters.len(), wavelengths_um.len(), angles_deg.len());
    let entries: Vec<(usize, usize, usize)> = (0..nw)
        .flat_map(|w| (0..na).flat_map(move |a| (0..np).map(move |p| (p, w, a))))
        .collect();
    let v = solve_layer_entries(
        model,
        diameters,
        wavelengths_um,
        angles_deg,
        &entries,
        options,
        progress,
    )?;
    let empty = vec![vec![vec![c64::new(0.0, 0.0); na]; nw]; np];
    let mut t = [empty.clone(), empty.clone(), empty.clone(), empty];
    for (&(p, w, a), x) in entries.iter().zip(v) {
        for (q, tab) in t.iter_mut().enumerate() {
            tab[p][w][a] = x[q];
        }
    }
    let [t_te, t_tm, r_te, r_tm] = t;
    Ok(LayerRaw {
        t_te,
        t_tm,
        r_te,
        r_tm,
    })
}

/// The post layer's four numbers (`t_te`, `t_tm`, `r_te`, `r_tm`) for a list of
/// `(post, wavelength, angle)` entries, in the list's order: one plan per (wavelength, angle)
/// that the list touches, in parallel over those pairs.
pub fn solve_layer_entries(
    model: &CellModel,
    diameters: &[f64],
    wavelengths_um: &[f64],
    angles_deg: &[f64],
    entries: &[(usize, usize, usize)],
    options: RcwaOptions,
    progress: &Progress,
) -> Result<Vec<[c64; 4]>> {
    let mut groups: Vec<((usize, usize), Vec<usize>)> = Vec::new();
    for (k, &(_, w, a)) in entries.iter().enumerate() {
        match groups.iter_mut().find(|g| g.0 == (w, a)) {
            Some(g) => g.1.push(k),
            None => groups.push(((w, a), vec![k])),
        }
    }
    let solved: Vec<Vec<[c64; 4]>> = groups
        .par_iter()
        .map(|((w, a), ks)| {
            let plan = model.layer_plan(wavelengths_um[*w], angles_deg[*a], options)?;
            ks.iter()
                .map(|&k| {
                    let d = diameters[entries[k].0];
                    let r = plan.solve(Pattern::Disc { diameter_um: d })?;
                    progress.inc(1);
                    Ok([
                        r.te.t0_tangential,
                        r.tm.t0_tangential,
                        r.te.r0_exit_tangential,
                        r.tm.r0_exit_tangential,
                    ])
                })
                .collect()
        })
        .collect::<Result<_>>()?;
    let mut out = vec![[c64::new(0.0, 0.0); 4]; entries.len()];
    for (g, row) in groups.iter().zip(solved) {
        for (&k, v) in g.1.iter().zip(row) {
            out[k] = v;
        }
    }
    Ok(out)
}

/// The cover film of `model` at `wavelength_um`.
pub fn film(model: &CellModel, wavelength_um: f64) -> Result<ExitFilm> {
    Ok(ExitFilm {
        wavelength_um,
        thickness_um: model.cell.cover_thickness_um - model.cell.post_height_um,
        n_cover: model.silica.n(wavelength_um)?,
        n_exit: 1.0,
    })
}

/// Power amplitude of the post layer composed with the cover film: light arriving at
/// `angle_in_deg` in the substrate with layer transmission `t`, leaving at transverse `s_out`
/// where the layer reflects `r_out` back.
pub fn compose(
    film: &ExitFilm,
    t: c64,
    angle_in_deg: f64,
    r_out: c64,
    s_out: f64,
    tm: bool,
) -> c64 {
    let n = film.n_cover;
    let s_in = n * angle_in_deg.to_radians().sin();
    let a = incoming(t, n, s_in, tm) * film.factor(r_out, s_out, tm);
    c64::new(a.re, a.im)
}

/// The uniform array's response of a layer table: every entry composed with its wavelength's
/// film (`films[w]`), leaving at the incident direction (`s_out = s_in`).
pub fn compose_layer(layer: &LayerRaw, films: &[ExitFilm], angles_deg: &[f64]) -> RawTables {
    let composed = |t: &Raw, r: &Raw, tm: bool| -> Raw {
        t.iter()
            .zip(r)
            .map(|(tp, rp)| {
                tp.iter()
                    .zip(rp)
                    .enumerate()
                    .map(|(w, (tw, rw))| {
                        tw.iter()
                            .zip(rw)
                            .zip(angles_deg)
                            .map(|((&t, &r), &a)| {
                                let s_in = films[w].n_cover * a.to_radians().sin();
                                compose(&films[w], t, a, r, s_in, tm)
                            })
                            .collect()
                    })
                    .collect()
            })
            .collect()
    };
    RawTables {
        te: composed(&layer.t_te, &layer.r_te, false),
        tm: composed(&layer.t_tm, &layer.r_tm, true),
    }
}

/// A raw table as the library file holds it: posts in `order`, each entry rotated by `r`,
/// as `[re, im]`.
pub fn file_table(t: &Raw, r: c64, order: &[usize]) -> Vec<Vec<Vec<[f64; 2]>>> {
    order
        .iter()
        .map(|&i| {
            t[i].iter()
                .map(|a| {
                    a.iter()
                        .map(|&v| {
                            let z = v * r;
                            [z.re, z.im]
                        })
                        .collect()
                })
                .collect()
        })
        .collect()
}
