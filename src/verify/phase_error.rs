//! Phase error of the masks as drawn: for each post, the realised phase (the library phase of
//! the post its polygon matches, at the local incidence angle of `design.json` when the layout
//! chose posts for it, i.e. arg(t_TE + t_TM) as layout's complex lookup uses it, with the exit
//! at the direction the design sends the light when the library has post-layer tables, else
//! at normal incidence; corrected to first order by the library's dphase/dd for the drawn diameter's
//! error) against the designed phase at its site, after removing the optimal
//! global phase offset: a first estimate c0 = arg sum exp(i (realised - designed)) (circular
//! mean over every 8th row of sites), then one pass over every post accumulating the wrapped
//! residuals r = wrap(realised - designed - c0); the offset is c = c0 + mean(r), the
//! least-squares optimum for those residuals, and RMS and maximum are taken about it. RMS and maximum error, histogram, radial profile, a downsampled
//! map, the Marechal Strehl estimate exp(-sigma^2), and the local sampling 2 pi / (p |dphi/dr|)
//! with the aliased area (< 2 posts per 2 pi).

use crate::design::EvenPhase;
use crate::mask::shapes::{Match, ShapeTable};
use crate::mask::sites::{decode, PostId, Posts};
use crate::pdk::Library;
use rayon::prelude::*;
use serde::Serialize;
use std::f64::consts::{PI, TAU};

/// Resolutions of the phase-error report.
pub struct PhaseGrid {
    pub map_pixels: usize,
    pub histogram_bins: usize,
    pub radial_bins: usize,
}

/// `phase_error.json`.
#[derive(Debug, Clone, Serialize)]
pub struct PhaseErrorReport {
    /// The PDK folder and library whose phases the masks were compared with (set by the stage).
    pub pdk: Option<crate::pdk::PdkRecord>,
    pub rms_rad: f64,
    pub max_rad: f64,
    pub marechal_strehl: f64,
    pub aliased_area_fraction: f64,
    /// Global offset removed (rad).
    pub offset_rad: f64,
    pub offset_definition: &'static str,
    /// The circular-mean first estimate c0 (rad).
    pub offset_first_estimate_rad: f64,
    pub posts: u64,
    /// Posts left out (no library match).
    pub posts_unmatched: u64,
    /// Histogram of the error: bin edges from -pi to pi, counts.
    pub histogram_edges_rad: Vec<f64>,
    pub histogram_counts: Vec<u64>,
    /// Radial profile: bin centre radius (um), RMS error (rad), posts.
    pub radial_um: Vec<f64>,
    pub radial_rms_rad: Vec<f64>,
    pub radial_posts: Vec<u64>,
    /// Local sampling: radius (um) and posts per 2 pi.
    pub sampling_radius_um: Vec<f64>,
    pub sampling_posts_per_2pi: Vec<f64>,
    /// Smallest radius where the sampling falls below 2 posts per 2 pi (um).
    pub aliased_from_radius_um: Option<f64>,
    /// RMS error map (rad), `map_pixels^2`, row-major from (-R, -R); NaN where empty.
    #[serde(skip)]
    pub map_rms_rad: Vec<f64>,
    #[serde(skip)]
    pub map_pixels: usize,
    pub wavelength_um: f64,
    pub pitch_um: f64,
    pub radius_um: f64,
}

/// Wrap into [-pi, pi) (floor-based: cheaper than `rem_euclid`).
fn wrap(x: f64) -> f64 {
    let y = x + PI;
    y - TAU * (y * (1.0 / TAU)).floor() - PI
}

/// Realised phase of each shape at normal incidence (None when unmatched), and the matched
/// post and diameter correction.
fn shape_phase(shapes: &ShapeTable, lib: &Library) -> Vec<Option<(usize, f64)>> {
    shapes
        .shapes
        .iter()
        .map(|s| match s.matched {
            Match::Post(k, e) => Some((k, lib.posts[k].dphase_dd_rad_per_nm * e)),
            Match::None(_) => None,
        })
        .collect()
}

/// Radial bins of the angle-dependent phase table.
const ANGLE_BINS: usize = 2048;

/// Per post, the phase arg(t_TE + t_TM) at the local incidence of each radial bin (or the
/// normal-incidence library phase in a single bin when no angles are given).
fn post_phase_tables(inp: &PhaseInputs) -> Vec<Vec<f64>> {
    use crate::pdk::Polarisation::{Te, Tm};
    let lib = inp.library;
    let w = inp.wavelength_um;
    // With post-layer tables, the exit at the direction the design sends the light there (as
    // layout's per-radius lookup); else the plane wave's.
    let film = lib.exit_film(w);
    (0..lib.posts.len())
        .map(|k| match inp.incidence {
            None => vec![lib.posts[k].phase_rad],
            Some(d) => (0..ANGLE_BINS)
                .map(|b| {
                    let r = (b as f64 + 0.5) * inp.radius_um / ANGLE_BINS as f64;
                    match &film {
                        Some(f) => {
                            let (a, s_out) = d.incidence_and_leaving(r, f.n_cover, w);
                            let te = lib.leaving(k, w, a, s_out, Te).expect("layer tables");
                            let tm = lib.leaving(k, w, a, s_out, Tm).expect("layer tables");
                            (te + tm).arg()
                        }
                        None => {
                            let a = d.mean_angle_deg(r);
                            (lib.transmission(k, w, a, Te) + lib.transmission(k, w, a, Tm)).arg()
                        }
                    }
                })
                .collect(),
        })
        .collect()
}

struct Acc {
    n: u64,
    miss: u64,
    sum1: f64,
    sum2: f64,
    rmin: f64,
    rmax: f64,
    hist: Vec<u64>,
    rad1: Vec<f64>,
    rad2: Vec<f64>,
    radn: Vec<u64>,
    map1: Vec<f64>,
    map2: Vec<f64>,
    mapn: Vec<u32>,
    z: (f64, f64),
}

impl Acc {
    fn new(g: &PhaseGrid, with_bins: bool) -> Self {
        let (h, r, m) = if with_bins {
            (g.histogram_bins, g.radial_bins, g.map_pixels * g.map_pixels)
        } else {
            (0, 0, 0)
        };
        Acc {
            n: 0,
            miss: 0,
            sum1: 0.0,
            sum2: 0.0,
            rmin: f64::INFINITY,
            rmax: f64::NEG_INFINITY,
            hist: vec![0; h],
            rad1: vec![0.0; r],
            rad2: vec![0.0; r],
            radn: vec![0; r],
            map1: vec![0.0; m],
            map2: vec![0.0; m],
            mapn: vec![0; m],
            z: (0.0, 0.0),
        }
    }
    fn merge(mut self, o: Acc) -> Acc {
        self.n += o.n;
        self.miss += o.miss;
        self.sum1 += o.sum1;
        self.sum2 += o.sum2;
        self.rmin = self.rmin.min(o.rmin);
        self.rmax = self.rmax.max(o.rmax);
        self.z = (self.z.0 + o.z.0, self.z.1 + o.z.1);
        for (a, b) in self.hist.iter_mut().zip(o.hist) {
            *a += b;
        }
        for (a, b) in self.rad1.iter_mut().zip(o.rad1) {
            *a += b;
        }
        for (a, b) in self.rad2.iter_mut().zip(o.rad2) {
            *a += b;
        }
        for (a, b) in self.map1.iter_mut().zip(o.map1) {
            *a += b;
        }
        for (a, b) in self.radn.iter_mut().zip(o.radn) {
            *a += b;
        }
        for (a, b) in self.map2.iter_mut().zip(o.map2) {
            *a += b;
        }
        for (a, b) in self.mapn.iter_mut().zip(o.mapn) {
            *a += b;
        }
        self
    }
}

/// Inputs of the phase-error computation.
pub struct PhaseInputs<'a> {
    pub phase: &'a EvenPhase,
    /// Local incidence against radius (design.json); `None`: normal incidence.
    pub incidence: Option<&'a crate::design::DesignFile>,
    pub library: &'a Library,
    pub wavelength_um: f64,
    pub radius_um: f64,
    pub dbu_um: f64,
}

/// Compute the report over every post.
pub fn run(posts: &Posts, inp: &PhaseInputs, g: &PhaseGrid) -> PhaseErrorReport {
    let shapes = posts.shapes;
    let sp = shape_phase(shapes, inp.library);
    let tables = post_phase_tables(inp);
    let realised = |shape: u32, x: f64, y: f64| -> Option<f64> {
        let (k, corr) = sp[shape as usize]?;
        let t = &tables[k];
        let b = if t.len() == 1 {
            0
        } else {
            (((x * x + y * y).sqrt() / inp.radius_um * ANGLE_BINS as f64) as usize)
                .min(ANGLE_BINS - 1)
        };
        Some(t[b] + corr)
    };
    let grid = &posts.grid;
    let q_um = grid.pitch as f64 * inp.dbu_um;
    let r_um = inp.radius_um;
    // Each post: (site position um, realised phase or None).
    let visit = |acc: &mut Acc, x: f64, y: f64, psi: Option<f64>, c: f64, bins: bool| {
        let Some(psi) = psi else {
            acc.miss += 1;
            return;
        };
        let e = psi - inp.phase.phase_r2(x * x + y * y);
        if !bins {
            acc.z.0 += e.cos();
            acc.z.1 += e.sin();
            acc.n += 1;
            return;
        }
        let e = wrap(e - c);
        acc.n += 1;
        acc.sum1 += e;
        acc.sum2 += e * e;
        acc.rmin = acc.rmin.min(e);
        acc.rmax = acc.rmax.max(e);
        let hb = ((e + PI) * (g.histogram_bins as f64 / TAU)) as usize;
        acc.hist[hb.min(g.histogram_bins - 1)] += 1;
        let rb = ((x * x + y * y).sqrt() * (g.radial_bins as f64 / r_um)) as usize;
        let rb = rb.min(g.radial_bins - 1);
        acc.rad1[rb] += e;
        acc.rad2[rb] += e * e;
        acc.radn[rb] += 1;
        let m = g.map_pixels;
        let sc = m as f64 / (2.0 * r_um);
        let px = ((x + r_um) * sc).clamp(0.0, m as f64 - 1.0) as usize;
        let py = ((y + r_um) * sc).clamp(0.0, m as f64 - 1.0) as usize;
        acc.map1[py * m + px] += e;
        acc.map2[py * m + px] += e * e;
        acc.mapn[py * m + px] += 1;
    };
    let pass = |c: f64, bins: bool| -> Acc {
        let h = grid.half;
        let step = if bins { 1 } else { 8 };
        // Deterministic sums whatever the thread count: rows are dealt to a fixed number of
        // accumulators (row j to lane j mod LANES), each summed in row order, and the lanes
        // merged in lane order (a rayon fold/reduce would split at run-time-dependent points
        // and change the last bits of every sum).
        const LANES: i64 = 16;
        let lanes: Vec<Acc> = (0..LANES)
            .into_par_iter()
            .map(|lane| {
                let mut acc = Acc::new(g, bins);
                let mut j = -h + (lane - (-h)).rem_euclid(LANES);
                while j <= h {
                    if j.rem_euclid(step) == 0 {
                        for i in -h..=h {
                            let code = grid.get(i, j);
                            if code != 0 {
                                visit(
                                    &mut acc,
                                    i as f64 * q_um,
                                    j as f64 * q_um,
                                    realised(decode(code).0, i as f64 * q_um, j as f64 * q_um),
                                    c,
                                    bins,
                                );
                            }
                        }
                    }
                    j += LANES;
                }
                acc
            })
            .collect();
        let mut acc = lanes.into_iter().fold(Acc::new(g, bins), Acc::merge);
        for k in 0..posts.irregular.len() {
            let p = posts.centroid(PostId::Irr(k));
            let (i, j) = grid.nearest(p);
            let (x, y) = (i as f64 * q_um, j as f64 * q_um);
            let psi = realised(posts.irregular[k].shape, x, y);
            visit(&mut acc, x, y, psi, c, bins);
        }
        acc
    };
    let z = pass(0.0, false);
    let c0 = z.z.1.atan2(z.z.0);
    let acc = pass(c0, true);
    let nn = acc.n.max(1) as f64;
    let mean = acc.sum1 / nn;
    let offset = c0 + mean;
    let rms = if acc.n > 0 {
        (acc.sum2 / nn - mean * mean).max(0.0).sqrt()
    } else {
        f64::NAN
    };
    let max = if acc.n > 0 {
        (acc.rmax - mean).abs().max((acc.rmin - mean).abs())
    } else {
        f64::NAN
    };
    // RMS of (r - mean) from accumulated sums.
    let ms = |s1: f64, s2: f64, n: f64| {
        ((s2 - 2.0 * mean * s1 + n * mean * mean) / n)
            .max(0.0)
            .sqrt()
    };
    // Local sampling on a fine radial grid; aliased area by integration.
    let nr = 400;
    let (mut srad, mut spp) = (Vec::with_capacity(nr), Vec::with_capacity(nr));
    let (mut aliased, mut total) = (0.0, 0.0);
    let mut first = None;
    for k in 0..nr {
        let r = (k as f64 + 0.5) / nr as f64 * r_um;
        let gph = inp.phase.dphase_dr(r).abs();
        let ppp = if gph > 0.0 {
            TAU / (q_um * gph)
        } else {
            f64::INFINITY
        };
        srad.push(r);
        spp.push(ppp.min(1e6));
        total += r;
        if ppp < 2.0 {
            aliased += r;
            first.get_or_insert(r);
        }
    }
    let m = g.map_pixels;
    let map: Vec<f64> = (0..m * m)
        .map(|k| {
            if acc.mapn[k] > 0 {
                ms(acc.map1[k], acc.map2[k], acc.mapn[k] as f64)
            } else {
                f64::NAN
            }
        })
        .collect();
    PhaseErrorReport {
        pdk: None,
        rms_rad: rms,
        max_rad: max,
        marechal_strehl: (-rms * rms).exp(),
        aliased_area_fraction: aliased / total,
        offset_rad: offset,
        offset_definition: "c = c0 + mean(r), r = wrap(realised - designed - c0) into [-pi, pi), c0 = arg sum exp(i (realised - designed)) over every 8th row of sites: the least-squares offset; errors are r - mean(r)",
        offset_first_estimate_rad: c0,
        posts: acc.n,
        posts_unmatched: acc.miss,
        histogram_edges_rad: (0..=g.histogram_bins).map(|k| -PI + TAU * k as f64 / g.histogram_bins as f64 - mean).collect(),
        histogram_counts: acc.hist,
        radial_um: (0..g.radial_bins).map(|k| (k as f64 + 0.5) / g.radial_bins as f64 * r_um).collect(),
        radial_rms_rad: (0..g.radial_bins).map(|k| if acc.radn[k] > 0 { ms(acc.rad1[k], acc.rad2[k], acc.radn[k] as f64) } else { f64::NAN }).collect(),
        radial_posts: acc.radn,
        sampling_radius_um: srad,
        sampling_posts_per_2pi: spp,
        aliased_from_radius_um: first,
        map_rms_rad: map,
        map_pixels: m,
        wavelength_um: inp.wavelength_um,
        pitch_um: q_um,
        radius_um: r_um,
    }
}
