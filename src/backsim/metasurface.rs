//! The metasurface as one complex transmission per lattice site (local periodic
//! approximation): each post transmits the zero-order coefficient the PDK tabulates for an
//! infinite array of identical posts, at the wavelength and at the incidence angle in the
//! substrate. Neglected: near-field coupling between unlike neighbours, the spread of
//! incidence angles within the aperture's diffracted field (one angle per field is used: the
//! plane wave's, exact away from the aperture's shadow edge), higher lattice orders
//! (evanescent in air for the PDK's wavelengths and a 220 nm pitch) and polarisation
//! conversion. Posts come from a [`PostSource`]: the GDS masks ([`crate::mask::MaskPosts`]) or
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
