//! Lookup: target phase at a lattice site -> one of the library's posts. Each post's response
//! at an angle is reduced to the error `E_k(w) = c_k - (px_k cos w + py_k sin w)` against the
//! target `A exp(i w)`: for the complex rule `sum_pol |t_k,pol - A e^{iw}|^2` (TE and TM, minus
//! a constant), for the phase-only rule `-cos(w - arg t_k)`. The argmin (lowest index on ties)
//! is tabulated once per angle over the wrapped phase; a bin that contains a decision boundary
//! (found exactly, as zeros of the difference sinusoid) is marked and resolved exactly per site.

use super::options::{LayoutOptions, LookupRule};
use crate::design::DesignFile;
use crate::error::{Error, Result};
use crate::pdk::{Library, Polarisation};
use std::f64::consts::TAU;

/// Marker of a bin that holds a decision boundary.
const AMBIGUOUS: u8 = u8::MAX;

/// One angle's decision data.
#[derive(Debug, Clone)]
struct AngleTable {
    c: Vec<f64>,
    px: Vec<f64>,
    py: Vec<f64>,
    choice: Vec<u8>,
}

impl AngleTable {
    fn error(&self, k: usize, w: f64) -> f64 {
        self.c[k] - (self.px[k] * w.cos() + self.py[k] * w.sin())
    }

    /// Exact argmin, lowest index on ties.
    fn exact(&self, w: f64) -> u8 {
        let (cw, sw) = (w.cos(), w.sin());
        let mut best = 0;
        let mut best_e = f64::INFINITY;
        for k in 0..self.c.len() {
            let e = self.c[k] - (self.px[k] * cw + self.py[k] * sw);
            if e < best_e {
                best_e = e;
                best = k;
            }
        }
        best as u8
    }

    /// Whether E_k - E_b has a zero in [lo, hi] (or k ties b there).
    fn crosses(&self, k: usize, b: usize, lo: f64, hi: f64) -> bool {
        let s = self.c[k] - self.c[b];
        let p = self.px[k] - self.px[b];
        let q = self.py[k] - self.py[b];
        let rho = p.hypot(q);
        let scale = 1e-12 * (1.0 + self.c[k].abs() + self.c[b].abs() + rho);
        if rho <= scale {
            return s.abs() <= scale;
        }
        if s.abs() > rho {
            return false;
        }
        let beta = q.atan2(p);
        let a = (s / rho).clamp(-1.0, 1.0).acos();
        let eps = 1e-9;
        [beta + a, beta - a].iter().any(|&z| {
            let z = z.rem_euclid(TAU);
            // A zero at z or z +- 2 pi inside the bin.
            [z - TAU, z, z + TAU]
                .iter()
                .any(|&zz| zz >= lo - eps && zz <= hi + eps)
        })
    }

    fn build(c: Vec<f64>, px: Vec<f64>, py: Vec<f64>, bins: usize) -> Self {
        let mut t = AngleTable {
            c,
            px,
            py,
            choice: Vec::with_capacity(bins),
        };
        let width = TAU / bins as f64;
        for i in 0..bins {
            let (lo, hi) = (i as f64 * width, (i + 1) as f64 * width);
            let b = t.exact(0.5 * (lo + hi)) as usize;
            let ambiguous = (0..t.c.len()).any(|k| k != b && t.crosses(k, b, lo, hi));
            t.choice.push(if ambiguous { AMBIGUOUS } else { b as u8 });
        }
        t
    }
}

/// The lookup plan: built once per layout, queried per site.
#[derive(Debug, Clone)]
pub struct LookupPlan {
    tables: Vec<AngleTable>,
    bins_per_rad: f64,
    bins: usize,
    /// Target amplitude A used by the complex rule.
    pub amplitude: f64,
    /// Angle step (deg) of the tables; `None` when only normal incidence is used.
    pub angle_step_deg: Option<f64>,
    /// Radius step (um) of the tables when they are per radius (the library has post-layer
    /// tables: each radius's incidence and leaving direction, `pdk::exit`); then
    /// `tables[1 + i]` is for radius `i * step` and `angle_step_deg` is `None`.
    pub radius_step_um: Option<f64>,
    /// Ambiguous bins (resolved exactly per site) in the normal-incidence table.
    pub ambiguous_bins: usize,
}

impl LookupPlan {
    /// Build the tables for `library` at `wavelength_um`; angle tables up to the largest mean
    /// local incidence of `design` when `opts.use_local_angle` and the design has angles.
    pub fn new(
        library: &Library,
        wavelength_um: f64,
        design: &DesignFile,
        opts: &LayoutOptions,
    ) -> Result<Self> {
        let n = library.posts.len();
        if !(2..=254).contains(&n) {
            return Err(Error::input(
                "library",
                "posts",
                format!("{n} posts (allowed: 2 to 254)"),
            ));
        }
        let (w0, w1) = library.wavelength_range_um();
        if wavelength_um < w0 - 1e-9 || wavelength_um > w1 + 1e-9 {
            return Err(Error::input(
                "library",
                "table.wavelengths_um",
                format!(
                    "design wavelength {wavelength_um} um is outside the library's {w0}..{w1} um"
                ),
            ));
        }
        let resp = |k: usize, a: f64| {
            [
                library.transmission(k, wavelength_um, a, Polarisation::Te),
                library.transmission(k, wavelength_um, a, Polarisation::Tm),
            ]
        };
        // Per radius: the incidence there and the direction the design sends the light
        // (meridional: s_out = n sin(theta_in) + (lambda / 2 pi) dphi/dr).
        let resp_leaving = |k: usize, a: f64, s_out: f64| -> Option<[num_complex::Complex64; 2]> {
            Some([
                library.leaving(k, wavelength_um, a, s_out, Polarisation::Te)?,
                library.leaving(k, wavelength_um, a, s_out, Polarisation::Tm)?,
            ])
        };
        let amplitude = if opts.target_amplitude > 0.0 {
            opts.target_amplitude
        } else {
            (0..n)
                .map(|k| {
                    let t = resp(k, 0.0);
                    0.5 * (t[0].norm() + t[1].norm())
                })
                .sum::<f64>()
                / n as f64
        };
        let table_of = |t_of: &dyn Fn(usize) -> [num_complex::Complex64; 2]| {
            let mut c = Vec::with_capacity(n);
            let mut px = Vec::with_capacity(n);
            let mut py = Vec::with_capacity(n);
            for k in 0..n {
                let t = t_of(k);
                let s = t[0] + t[1];
                match opts.lookup {
                    LookupRule::Complex => {
                        c.push(t[0].norm_sqr() + t[1].norm_sqr());
                        px.push(2.0 * amplitude * s.re);
                        py.push(2.0 * amplitude * s.im);
                    }
                    LookupRule::Phase => {
                        let m = s.norm().max(1e-300);
                        c.push(0.0);
                        px.push(s.re / m);
                        py.push(s.im / m);
                    }
                }
            }
            AngleTable::build(c, px, py, opts.lookup_bins)
        };
        let table_at = |a: f64| table_of(&|k| resp(k, a));
        let use_angle = opts.use_local_angle && !design.local_incidence.is_empty();
        let mut tables = vec![table_at(0.0)];
        let step_r = design
            .local_incidence
            .windows(2)
            .map(|w| w[1].radius_um - w[0].radius_um)
            .fold(f64::INFINITY, f64::min);
        let per_radius = use_angle
            && library.exit_film(wavelength_um).is_some()
            && step_r.is_finite()
            && step_r > 0.0;
        let mut radius_step_um = None;
        if per_radius {
            let n_cover = library.exit_film(wavelength_um).expect("checked").n_cover;
            let r_max = design.local_incidence.last().map_or(0.0, |l| l.radius_um);
            let rows = (r_max / step_r).ceil() as usize + 1;
            for i in 0..rows {
                let r = i as f64 * step_r;
                let (a, s_out) = design.incidence_and_leaving(r, n_cover, wavelength_um);
                let t: Vec<[num_complex::Complex64; 2]> = (0..n)
                    .map(|k| resp_leaving(k, a, s_out).expect("layer tables"))
                    .collect();
                tables.push(table_of(&|k| t[k]));
            }
            radius_step_um = Some(step_r);
        } else if use_angle {
            let max = design
                .local_incidence
                .iter()
                .map(|l| l.mean_deg)
                .fold(0.0, f64::max);
            let nb = (max / opts.angle_step_deg).ceil() as usize + 1;
            for b in 1..=nb {
                tables.push(table_at(b as f64 * opts.angle_step_deg));
            }
        }
        let ambiguous_bins = tables[0].choice.iter().filter(|&&c| c == AMBIGUOUS).count();
        Ok(LookupPlan {
            tables,
            bins_per_rad: opts.lookup_bins as f64 / TAU,
            bins: opts.lookup_bins,
            amplitude,
            angle_step_deg: (use_angle && !per_radius).then_some(opts.angle_step_deg),
            radius_step_um,
            ambiguous_bins,
        })
    }

    /// Angle-table index for a local incidence angle (deg).
    pub fn angle_bin(&self, angle_deg: f64) -> usize {
        match self.angle_step_deg {
            None => 0,
            Some(s) => ((angle_deg / s).round() as usize).min(self.tables.len() - 1),
        }
    }

    /// The table for a site at radius `r_um` whose mean local incidence is `angle_deg()`.
    #[inline]
    pub fn bin_at(&self, r_um: f64, angle_deg: impl Fn() -> f64) -> usize {
        if let Some(step) = self.radius_step_um {
            return (1 + (r_um / step).round() as usize).min(self.tables.len() - 1);
        }
        match self.angle_step_deg {
            Some(_) => self.angle_bin(angle_deg()),
            None => 0,
        }
    }

    /// The post for wrapped phase `w` in [0, 2 pi) at angle table `bin` (table, then exact).
    #[inline]
    pub fn choose(&self, w: f64, bin: usize) -> u8 {
        let t = &self.tables[bin];
        let i = ((w * self.bins_per_rad) as usize).min(self.bins - 1);
        match t.choice[i] {
            AMBIGUOUS => t.exact(w),
            c => c,
        }
    }

    /// The post by direct minimisation (no table), for tests.
    pub fn choose_exact(&self, w: f64, bin: usize) -> u8 {
        self.tables[bin].exact(w)
    }

    /// Error of post `k` at wrapped phase `w`, angle table `bin` (for tests and reports).
    pub fn error(&self, k: usize, w: f64, bin: usize) -> f64 {
        self.tables[bin].error(k, w)
    }
}
