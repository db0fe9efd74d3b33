//! The metasurface as one complex transmission per lattice site (local periodic
//! approximation): each post transmits the zero-order coefficient the PDK tabulates for an
//! infinite array of identical posts, at the wavelength and at the incidence angle in the
//! substrate. Neglected: near-field coupling between unlike neighbours, the spread of
//! incidence angles within the aperture's diffracted field (one angle per field is used: the
//! plane wave's, exact away from the aperture's shadow edge), higher lattice orders
//! (evanescent in air for the PDK's wavelengths and a 220 nm pitch) and polarisation
//! conversion. The exit into air is taken at the direction the light leaves each site
//! ([`apply_leaving`], `pdk::exit`) when the library carries the post layer's own response,
//! else at the plane wave's ([`post_table`], [`apply`]). Posts come from a [`PostSource`]: the GDS masks ([`crate::mask::MaskPosts`]) or
//! the design's phase looked up in the library ([`DesignPosts`], when there is no mask).

use crate::design::EvenPhase;
use crate::error::{Error, Result};
pub use crate::mask::{PostSource, NO_POST};
use crate::pdk::{Library, Polarisation};
use num_complex::Complex64;
use rayon::prelude::*;
use std::f64::consts::TAU;

/// Posts from the design's phase: at each site inside the metasurface radius, the library
/// post whose normal-incidence phase at the design wavelength is nearest the target (mod
/// 2 pi). This is the phase-only nearest rule; the layout may use another rule, which is why
/// the masks themselves are the intended source.
#[derive(Debug, Clone)]
pub struct DesignPosts {
    pub phase: EvenPhase,
    pub radius_um: f64,
    pub pitch_um: f64,
    pub post_phases_rad: Vec<f64>,
}

impl DesignPosts {
    /// From the design phase and a library.
    pub fn new(phase: EvenPhase, radius_um: f64, library: &Library) -> Self {
        DesignPosts {
            phase,
            radius_um,
            pitch_um: library.cell.pitch_um,
            post_phases_rad: library.posts.iter().map(|p| p.phase_rad).collect(),
        }
    }

    fn nearest(&self, target: f64) -> u8 {
        let mut best = 0;
        let mut best_d = f64::INFINITY;
        for (k, &pk) in self.post_phases_rad.iter().enumerate() {
            let d = (target - pk).rem_euclid(TAU);
            let d = d.min(TAU - d);
            if d < best_d {
                best_d = d;
                best = k;
            }
        }
        best as u8
    }
}

impl PostSource for DesignPosts {
    fn pitch_um(&self) -> f64 {
        self.pitch_um
    }
    fn post_count(&self) -> usize {
        self.post_phases_rad.len()
    }
    fn describe(&self) -> String {
        format!(
            "design phase looked up in the library (nearest phase, {} posts), not the GDS",
            self.post_count()
        )
    }
    fn post_at(&self, i: i64, j: i64) -> u8 {
        let (x, y) = (i as f64 * self.pitch_um, j as f64 * self.pitch_um);
        let r2 = x * x + y * y;
        if r2 <= self.radius_um * self.radius_um * (1.0 + 1e-12) {
            self.nearest(self.phase.phase_r2(r2))
        } else {
            NO_POST
        }
    }
}

/// The per-post transmissions at one wavelength, angle and polarisation; the last entry is
/// for sites without a post (bare surface, transmission 1).
pub fn post_table(
    library: &Library,
    wavelength_um: f64,
    angle_deg: f64,
    pol: Polarisation,
) -> Vec<Complex64> {
    let mut t: Vec<Complex64> = (0..library.posts.len())
        .map(|k| library.transmission(k, wavelength_um, angle_deg, pol))
        .collect();
    t.push(Complex64::new(1.0, 0.0));
    t
}

/// Check a source against a library: same pitch, no post index beyond the library.
pub fn check_source(source: &dyn PostSource, library: &Library) -> Result<()> {
    if (source.pitch_um() - library.cell.pitch_um).abs() > 1e-9 {
        return Err(Error::numerical(
            "backsim",
            format!(
                "masks do not match the PDK: lattice pitch {} um vs library {} um",
                source.pitch_um(),
                library.cell.pitch_um
            ),
        ));
    }
    if source.post_count() > library.posts.len() {
        return Err(Error::numerical(
            "backsim",
            format!(
                "masks do not match the PDK: {} post types vs {} in library `{}`",
                source.post_count(),
                library.posts.len(),
                library.material
            ),
        ));
    }
    Ok(())
}

/// Multiply `field` by the transmission of each site's post (`table` from [`post_table`]).
pub fn apply(field: &mut [Complex64], posts: &[u8], table: &[Complex64]) -> Result<()> {
    let last = table.len() - 1;
    let bad = posts
        .par_iter()
        .any(|&k| k != NO_POST && k as usize >= last);
    if bad {
        return Err(Error::numerical(
            "backsim",
            format!("masks do not match the PDK: a post index is >= the library's {last} posts"),
        ));
    }
    field
        .par_iter_mut()
        .zip(posts.par_iter())
        .for_each(|(f, &k)| {
            let idx = if k == NO_POST { last } else { k as usize };
            *f *= table[idx];
        });
    Ok(())
}

/// Bins of the exit tables over the leaving direction `|s|` in [0, 1).
const EXIT_BINS: usize = 2048;

/// The exit at the direction the light leaves (`pdk::exit`): for one case (wavelength and
/// incidence, built once for both incident polarisations), each post's incoming half for TE
/// and TM incidence and its exit factors for s- and p-polarised light against `|s_out|`. The last post entry is the bare site (no post:
/// the silica cover alone, which reflects nothing back).
#[derive(Debug, Clone)]
pub struct LeavingTables {
    /// Per entry, the incoming half for TE and for TM incidence.
    incoming: Vec<[Complex64; 2]>,
    exit_s: Vec<Vec<Complex64>>,
    exit_p: Vec<Vec<Complex64>>,
}

impl LeavingTables {
    /// The tables for `library` at `wavelength_um` and substrate incidence `angle_deg` (in
    /// the x-z plane); `None` when the library has no post-layer tables (then only the plane
    /// wave's exit is known: [`post_table`]).
    pub fn new(library: &Library, wavelength_um: f64, angle_deg: f64) -> Option<Self> {
        let film = library.exit_film(wavelength_um)?;
        let n = film.n_cover;
        let s_in = n * angle_deg.to_radians().sin();
        let np = library.posts.len();
        let half = |t: Complex64, tm| crate::pdk::exit::incoming(t, n, s_in, tm);
        let mut incoming = Vec::with_capacity(np + 1);
        for k in 0..np {
            let t = |p| library.layer_response(k, wavelength_um, angle_deg, p, false);
            incoming.push([
                half(t(Polarisation::Te)?, false),
                half(t(Polarisation::Tm)?, true),
            ]);
        }
        let bare = Complex64::new(1.0, 0.0);
        incoming.push([half(bare, false), half(bare, true)]);
        let table = |p: Polarisation| -> Option<Vec<Vec<Complex64>>> {
            let mut out = Vec::with_capacity(np + 1);
            for k in 0..=np {
                let mut row = Vec::with_capacity(EXIT_BINS + 1);
                for b in 0..=EXIT_BINS {
                    let s = b as f64 / EXIT_BINS as f64;
                    let angle_c = (s / n).asin().to_degrees();
                    let r = if k < np {
                        library.layer_response(k, wavelength_um, angle_c, p, true)?
                    } else {
                        Complex64::new(0.0, 0.0)
                    };
                    row.push(film.factor(r, s, p == Polarisation::Tm));
                }
                out.push(row);
            }
            Some(out)
        };
        Some(LeavingTables {
            incoming,
            exit_s: table(Polarisation::Te)?,
            exit_p: table(Polarisation::Tm)?,
        })
    }

    /// Exit factor of entry `k` (posts, then bare) for light leaving at `s = (sx, sy)`: the s-
    /// and p-factors mixed by the azimuth of `s` against the plane of incidence (the co-
    /// polarised part; the cross-polarised part, `(X_p - X_s) sin cos`, is dropped), for TE
    /// or TM (`tm`) incidence.
    #[inline]
    fn exit(&self, k: usize, sx: f64, sy: f64, tm: bool) -> Complex64 {
        let s2 = sx * sx + sy * sy;
        let s = s2.sqrt();
        let x = s * EXIT_BINS as f64;
        let b = x as usize;
        if b >= EXIT_BINS {
            return Complex64::new(0.0, 0.0);
        }
        let f = x - b as f64;
        let lerp = |t: &[Complex64]| t[b] * (1.0 - f) + t[b + 1] * f;
        let (xs, xp) = (lerp(&self.exit_s[k]), lerp(&self.exit_p[k]));
        let c2 = if s2 > 0.0 { sx * sx / s2 } else { 1.0 };
        // TE incidence (E along y): E.s_hat = cos, E.p_hat = sin of the azimuth; TM swaps.
        if tm {
            xs * (1.0 - c2) + xp * c2
        } else {
            xs * c2 + xp * (1.0 - c2)
        }
    }
}

/// Where the window lies and what deflects the light: sample `(i, j)` of the `n x n` window
/// lies in the cell of site `(site_x + s(i), s(j))`, `s(i) = (i - m c + m / 2) div m` with
/// `m = sub_m` samples per cell and axis (1: one sample per site, `s(i) = i - c`); the pitch,
/// the incident transverse direction `sin_t` (along x, in air), the wavelength and the design
/// phase (centred on the axis) whose gradient at the cell's centre sets where that cell sends
/// the light: `s_out = s_in + (lambda / 2 pi) grad phi`.
pub struct WindowGeometry<'a> {
    pub site_x: i64,
    pub c: i64,
    pub sub_m: usize,
    pub n: usize,
    pub pitch_um: f64,
    pub sin_t: f64,
    pub wavelength_um: f64,
    pub phase: &'a EvenPhase,
}

/// Multiply `field` by each site's transmission with the exit at the direction the light
/// leaves there ([`LeavingTables`]) for incident polarisation `pol`; sites where the field is
/// zero are skipped.
pub fn apply_leaving(
    field: &mut [Complex64],
    posts: &[u8],
    tables: &LeavingTables,
    pol: Polarisation,
    g: &WindowGeometry,
) -> Result<()> {
    let tm = pol == Polarisation::Tm;
    let last = tables.incoming.len() - 1;
    if posts
        .par_iter()
        .any(|&k| k != NO_POST && k as usize >= last)
    {
        return Err(Error::numerical(
            "backsim",
            format!("masks do not match the PDK: a post index is >= the library's {last} posts"),
        ));
    }
    let scale = g.wavelength_um / TAU;
    let m = g.sub_m.max(1) as i64;
    let site = |i: usize| (i as i64 - m * g.c + m / 2).div_euclid(m);
    field
        .par_chunks_mut(g.n)
        .zip(posts.par_chunks(g.n))
        .enumerate()
        .for_each(|(j, (row, prow))| {
            let y = site(j) as f64 * g.pitch_um;
            for (i, (f, &k)) in row.iter_mut().zip(prow).enumerate() {
                if f.re == 0.0 && f.im == 0.0 {
                    continue;
                }
                let x = (g.site_x + site(i)) as f64 * g.pitch_um;
                let r = x.hypot(y);
                let (gx, gy) = if r > 0.0 {
                    let d = scale * g.phase.dphase_dr(r) / r;
                    (d * x, d * y)
                } else {
                    (0.0, 0.0)
                };
                let idx = if k == NO_POST { last } else { k as usize };
                *f *= tables.incoming[idx][tm as usize] * tables.exit(idx, g.sin_t + gx, gy, tm);
            }
        });
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pdk::exit::{incoming, ExitFilm};
    use crate::pdk::{LayerTables, Library};

    /// A library whose posts are bare silica (t = 1, r = 0 in the layer tables): the leaving
    /// model must give the silica/air Fresnel amplitude at each site's own leaving direction,
    /// s-polarised where the light leaves in the plane of incidence (TE incident, azimuth 0)
    /// and p-polarised where it leaves across it (azimuth 90 deg).
    #[test]
    fn bare_posts_leave_with_fresnel_at_the_local_direction() {
        let mut lib = crate::backsim::synthetic::ideal_library(
            7,
            &Library::load(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/pdk/library_si_lowloss.json"
            ))
            .unwrap(),
        );
        lib.cell.cover_material = "fused_silica_malitson1965".into();
        let shape = |v: [f64; 2]| -> Vec<Vec<Vec<[f64; 2]>>> {
            vec![vec![vec![v; lib.table.angles_deg.len()]; lib.table.wavelengths_um.len()]; 7]
        };
        lib.layer = Some(LayerTables {
            t_te: shape([1.0, 0.0]),
            t_tm: shape([1.0, 0.0]),
            r_te: shape([0.0, 0.0]),
            r_tm: shape([0.0, 0.0]),
        });
        let wl = 0.532;
        let film: ExitFilm = lib.exit_film(wl).unwrap();
        let n = film.n_cover;
        // phi = a (r/R)^2: s = (lambda / 2 pi) 2 a r / R^2, 0.5 at r = 100 um.
        let r0 = 100.0;
        let a = 0.5 * TAU / wl * r0 / 2.0;
        let phase = EvenPhase {
            norm_radius_um: r0,
            coefficients_rad: vec![a],
        };
        let (nside, pitch) = (1001usize, 0.2);
        let g = WindowGeometry {
            site_x: 0,
            c: 500,
            sub_m: 1,
            n: nside,
            pitch_um: pitch,
            sin_t: 0.0,
            wavelength_um: wl,
            phase: &phase,
        };
        let tables = LeavingTables::new(&lib, wl, 0.0).unwrap();
        let mut field = vec![Complex64::new(1.0, 0.0); nside * nside];
        let posts = vec![3u8; nside * nside];
        apply_leaving(&mut field, &posts, &tables, Polarisation::Te, &g).unwrap();
        let at = |i: i64, j: i64| field[((j + 500) as usize) * nside + (i + 500) as usize];
        let want = |s: f64, tm: bool| {
            incoming(Complex64::new(1.0, 0.0), n, 0.0, tm)
                * film.factor(Complex64::new(0.0, 0.0), s, tm)
        };
        // Centre: normal exit.
        assert!((at(0, 0) - want(0.0, false)).norm() < 1e-12);
        // 80 um along x (s = 0.4, in the plane of incidence): s-polarised.
        let s = 0.4;
        assert!(
            (at(400, 0) - want(s, false)).norm() < 1e-6,
            "{} {}",
            at(400, 0),
            want(s, false)
        );
        // 80 um along y: p-polarised, and the two differ (Fresnel s != p at 0.4).
        assert!((at(0, 400) - want(s, true)).norm() < 1e-6);
        assert!((want(s, true) - want(s, false)).norm() > 1e-3);
        // Beyond s = 1 (r > 200 um, outside this window) nothing would leave; at r = 99 um
        // (s = 0.495) still transmitted, less than at normal.
        assert!(at(495, 0).norm() < at(0, 0).norm());
    }
}
