//! `design.json` as every later stage reads it, once: the even phase, the design wavelength,
//! the air gap and the local incidence angles (substrate) against radius. Layout, verify and
//! backsim all read this one type; other keys of the file ([`super::report::DesignReport`], the
//! design stage's whole report) are ignored, so the design stage can add to its file freely.
//! Also a reference-lens phase for tests and benches.

use super::EvenPhase;
use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Local incidence angle on the metasurface at one radius (degrees, in the substrate).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LocalIncidence {
    pub radius_um: f64,
    pub max_deg: f64,
    pub mean_deg: f64,
}

/// The keys of `design.json` that the later stages consume.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DesignFile {
    pub phase: EvenPhase,
    /// Design wavelength (um); layout falls back to the recipe's `optics.wavelength_um` when it
    /// is absent, verify requires it ([`DesignFile::wavelength`]).
    #[serde(default)]
    pub wavelength_um: Option<f64>,
    /// Air gap from the metasurface to the cover glass (um); the back-simulation requires it
    /// ([`DesignFile::air_gap`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub air_gap_um: Option<f64>,
    /// Local incidence against radius, ascending in radius (may be empty). In the file it is
    /// the design stage's table `{ rows: [{ radius_um, max_deg, mean_deg }] }`; rows that no ray
    /// crosses (angles null) are dropped, so lookups clamp to the outermost crossed radius.
    #[serde(default, with = "incidence_table")]
    pub local_incidence: Vec<LocalIncidence>,
    /// The recipe the design stage made the file for (absent in hand-written files).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub recipe: Option<String>,
    /// The metasurface diameter it was designed over (um; absent in hand-written files).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub metasurface_diameter_um: Option<f64>,
}

/// What a design.json must have been made for: the recipe's name, wavelength and metasurface.
#[derive(Debug, Clone, PartialEq)]
pub struct DesignOwner {
    pub recipe: String,
    pub wavelength_um: f64,
    pub metasurface_diameter_um: f64,
}

impl DesignOwner {
    /// The owner a recipe's stages expect.
    pub fn of(name: &str, system: &crate::system::System) -> Self {
        DesignOwner {
            recipe: name.to_string(),
            wavelength_um: system.optics.wavelength_um,
            metasurface_diameter_um: system.metasurface.diameter_um,
        }
    }
}

/// (De)serialisation of `local_incidence` in the design stage's table shape.
mod incidence_table {
    use super::LocalIncidence;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    #[derive(Serialize, Deserialize)]
    struct Table {
        rows: Vec<Row>,
    }

    #[derive(Serialize, Deserialize)]
    struct Row {
        radius_um: f64,
        #[serde(default)]
        max_deg: Option<f64>,
        #[serde(default)]
        mean_deg: Option<f64>,
    }

    pub fn serialize<S: Serializer>(v: &[LocalIncidence], s: S) -> Result<S::Ok, S::Error> {
        Table {
            rows: v
                .iter()
                .map(|l| Row {
                    radius_um: l.radius_um,
                    max_deg: Some(l.max_deg),
                    mean_deg: Some(l.mean_deg),
                })
                .collect(),
        }
        .serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<LocalIncidence>, D::Error> {
        let t = Table::deserialize(d)?;
        Ok(t.rows
            .into_iter()
            .filter_map(|r| match (r.max_deg, r.mean_deg) {
                (Some(max_deg), Some(mean_deg)) => Some(LocalIncidence {
                    radius_um: r.radius_um,
                    max_deg,
                    mean_deg,
                }),
                _ => None,
            })
            .collect())
    }
}

impl DesignFile {
    /// Check that the file was made for `owner`: each of its recipe name, wavelength and
    /// metasurface diameter that the file records must be the recipe's (a design made for
    /// another lens would be laid out, verified or simulated as if it were this one's).
    pub fn check_owner(&self, path: &Path, owner: &DesignOwner) -> Result<()> {
        let again = "re-run `metafab design` for this recipe, or pass the design made for it";
        if let Some(r) = self.recipe.as_deref().filter(|r| *r != owner.recipe) {
            return Err(Error::input(
                path,
                "recipe",
                format!("made for recipe `{r}`, not `{}`: {again}", owner.recipe),
            ));
        }
        if let Some(w) = self
            .wavelength_um
            .filter(|w| (w - owner.wavelength_um).abs() > 1e-9)
        {
            return Err(Error::input(
                path,
                "wavelength_um",
                format!(
                    "{w} um, but the recipe's optics.wavelength_um is {}: {again}",
                    owner.wavelength_um
                ),
            ));
        }
        if let Some(d) = self
            .metasurface_diameter_um
            .filter(|d| (d - owner.metasurface_diameter_um).abs() > 1e-6)
        {
            return Err(Error::input(
                path,
                "metasurface_diameter_um",
                format!(
                    "{d} um, but the recipe's metasurface.diameter_um is {}: {again}",
                    owner.metasurface_diameter_um
                ),
            ));
        }
        Ok(())
    }

    /// Read and check `design.json`.
    pub fn load(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let text = crate::io::read_text(path)?;
        let d: DesignFile = serde_json::from_str(&text)
            .map_err(|e| Error::input(path, format!("line {}", e.line()), e.to_string()))?;
        if let Some(g) = d.air_gap_um {
            if !(g.is_finite() && g > 0.0) {
                return Err(Error::input(path, "air_gap_um", format!("{g} must be > 0")));
            }
        }
        let p = &d.phase;
        if !(p.norm_radius_um.is_finite() && p.norm_radius_um > 0.0) {
            return Err(Error::input(path, "phase.norm_radius_um", "must be > 0"));
        }
        if p.coefficients_rad.is_empty() || p.coefficients_rad.iter().any(|c| !c.is_finite()) {
            return Err(Error::input(
                path,
                "phase.coefficients_rad",
                "must be a non-empty list of finite numbers",
            ));
        }
        if let Some(w) = d.wavelength_um {
            if !(w.is_finite() && w > 0.0) {
                return Err(Error::input(
                    path,
                    "wavelength_um",
                    format!("{w} must be > 0"),
                ));
            }
        }
        for (i, w) in d.local_incidence.windows(2).enumerate() {
            if w[1].radius_um.partial_cmp(&w[0].radius_um) != Some(std::cmp::Ordering::Greater) {
                return Err(Error::input(
                    path,
                    format!("local_incidence[{}].radius_um", i + 1),
                    "radii must be strictly ascending",
                ));
            }
        }
        for (i, l) in d.local_incidence.iter().enumerate() {
            if !(l.mean_deg.is_finite() && (0.0..90.0).contains(&l.mean_deg)) {
                return Err(Error::input(
                    path,
                    format!("local_incidence[{i}].mean_deg"),
                    format!("{} is out of range (allowed: 0 to 90)", l.mean_deg),
                ));
            }
        }
        Ok(d)
    }

    /// Load and check `design.json` for a metasurface of radius `radius_um`: the file's own
    /// checks, then [`DesignFile::check_phase`] at the design wavelength (`default_wavelength_um`
    /// when the file has none; `None`: the file must have one). Returns the file and that
    /// wavelength. What layout, verify and backsim each do first.
    pub fn load_checked(
        path: &Path,
        radius_um: f64,
        default_wavelength_um: Option<f64>,
    ) -> Result<(Self, f64)> {
        let d = Self::load(path)?;
        let wavelength_um = match (d.wavelength_um, default_wavelength_um) {
            (Some(w), _) | (None, Some(w)) => w,
            (None, None) => d.wavelength(path)?,
        };
        d.check_phase(path, radius_um, wavelength_um, Self::MAX_DEFLECTION)?;
        Ok((d, wavelength_um))
    }

    /// Largest local deflection (lambda / 2 pi) |dphi/dr| any later stage accepts without a
    /// substrate index: the generalised Snell's law bounds it by n_in + n_out, under 4 for
    /// every substrate into air a recipe can name.
    pub const MAX_DEFLECTION: f64 = 4.0;

    /// Check the phase over `0..=radius_um` (the metasurface) at `wavelength_um`: finite, and
    /// its local deflection (lambda / 2 pi) |dphi/dr| at most `max_deflection` (a larger
    /// gradient sends no light anywhere: the generalised Snell's law has no propagating
    /// solution). Catches coefficients or a normalisation radius that overflow or are absurd,
    /// which would otherwise wrap into a plausible-looking mask and a "passing" report.
    pub fn check_phase(
        &self,
        path: &Path,
        radius_um: f64,
        wavelength_um: f64,
        max_deflection: f64,
    ) -> Result<()> {
        const SAMPLES: usize = 4096;
        let k = wavelength_um / std::f64::consts::TAU;
        for i in 0..=SAMPLES {
            let r = radius_um * i as f64 / SAMPLES as f64;
            let (phi, d) = (self.phase.phase(r), self.phase.dphase_dr(r));
            if !phi.is_finite() || !d.is_finite() {
                return Err(Error::input(
                    path,
                    "phase",
                    format!("the phase is not finite at r = {r} um (coefficients or norm_radius_um overflow)"),
                ));
            }
            if k * d.abs() > max_deflection {
                return Err(Error::input(
                    path,
                    "phase",
                    format!(
                        "local deflection (lambda / 2 pi) |dphi/dr| = {:.3e} at r = {r} um exceeds {max_deflection} (no propagating light: not a lens this metasurface can make)",
                        k * d.abs()
                    ),
                ));
            }
        }
        Ok(())
    }

    /// The design wavelength (um), or an error naming the file and key when it is absent.
    pub fn wavelength(&self, path: &Path) -> Result<f64> {
        self.wavelength_um.ok_or_else(|| {
            Error::input(
                path,
                "wavelength_um",
                "missing (the design stage writes it)",
            )
        })
    }

    /// The air gap (um), or an error naming the file and key when it is absent.
    pub fn air_gap(&self, path: &Path) -> Result<f64> {
        self.air_gap_um
            .ok_or_else(|| Error::input(path, "air_gap_um", "missing (the design stage writes it)"))
    }

    /// Where the light meets and leaves the metasurface at radius `r_um`, meridionally: the
    /// mean local incidence (deg, substrate) and the transverse direction it leaves in,
    /// `s_out = n sin(theta_in) + (lambda / 2 pi) dphi/dr` (over k0; `n` the index the
    /// incidence is measured in). Layout's per-radius lookup and verify's phase error share it.
    pub fn incidence_and_leaving(&self, r_um: f64, n: f64, wavelength_um: f64) -> (f64, f64) {
        let a = self.mean_angle_deg(r_um);
        let s_out = n * a.to_radians().sin()
            + wavelength_um / std::f64::consts::TAU * self.phase.dphase_dr(r_um);
        (a, s_out)
    }

    /// Mean local incidence (deg) at radius `r_um`, linear between samples, clamped at the ends.
    pub fn mean_angle_deg(&self, r_um: f64) -> f64 {
        let t = &self.local_incidence;
        match t.len() {
            0 => 0.0,
            1 => t[0].mean_deg,
            _ => {
                if r_um <= t[0].radius_um {
                    return t[0].mean_deg;
                }
                let i = t.partition_point(|l| l.radius_um <= r_um);
                if i >= t.len() {
                    return t[t.len() - 1].mean_deg;
                }
                let (a, b) = (&t[i - 1], &t[i]);
                let f = (r_um - a.radius_um) / (b.radius_um - a.radius_um);
                a.mean_deg + f * (b.mean_deg - a.mean_deg)
            }
        }
    }

    /// A reference lens for tests and benchmarks: the least-squares fit of `terms` even terms
    /// to the hyperbolic phase `-k (sqrt(r^2 + f^2) - f)` over `0..=radius_um` (R = radius).
    pub fn reference_lens(radius_um: f64, focal_um: f64, wavelength_um: f64, terms: usize) -> Self {
        let k = 2.0 * std::f64::consts::PI / wavelength_um;
        let n = 400;
        let a = nalgebra::DMatrix::from_fn(n, terms, |i, j| {
            let u = (i as f64 / (n - 1) as f64).powi(2);
            u.powi(j as i32 + 1)
        });
        let b = nalgebra::DVector::from_fn(n, |i, _| {
            let r = radius_um * i as f64 / (n - 1) as f64;
            -k * ((r * r + focal_um * focal_um).sqrt() - focal_um)
        });
        let x = a
            .svd(true, true)
            .solve(&b, 1e-12)
            .expect("least squares of a full-rank Vandermonde");
        DesignFile {
            phase: EvenPhase {
                norm_radius_um: radius_um,
                coefficients_rad: x.iter().copied().collect(),
            },
            wavelength_um: Some(wavelength_um),
            air_gap_um: None,
            local_incidence: Vec::new(),
            recipe: None,
            metasurface_diameter_um: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_lens_fits() {
        let d = DesignFile::reference_lens(770.0, 570.0, 0.532, 5);
        let k = 2.0 * std::f64::consts::PI / 0.532;
        let mut worst: f64 = 0.0;
        for i in 0..=77 {
            let r = 10.0 * i as f64;
            let exact = -k * ((r * r + 570.0f64 * 570.0).sqrt() - 570.0);
            worst = worst.max((d.phase.phase(r) - exact).abs());
        }
        // Thousands of radians across the lens; the 5-term fit is within a few radians.
        assert!(d.phase.phase(770.0) < -3000.0);
        assert!(worst < 20.0, "{worst}");
    }

    #[test]
    fn absurd_or_overflowing_phases_are_refused() {
        // The reference lens (f = 570 um over R = 770 um: deflection sin = 0.80 at the rim)
        // passes; the same phase x 50, coefficients of 1e308, and a normalisation radius of
        // 1e-300 or 1e-3 um are refused, each naming the key.
        let p = Path::new("design.json");
        let ok = DesignFile::reference_lens(770.0, 570.0, 0.532, 5);
        ok.check_phase(p, 770.0, 0.532, DesignFile::MAX_DEFLECTION)
            .unwrap();
        let mut x50 = ok.clone();
        x50.phase
            .coefficients_rad
            .iter_mut()
            .for_each(|c| *c *= 50.0);
        let e = x50
            .check_phase(p, 770.0, 0.532, DesignFile::MAX_DEFLECTION)
            .unwrap_err()
            .to_string();
        assert!(e.contains("local deflection") && e.contains("phase"), "{e}");
        for (coeffs, norm) in [
            (vec![1e308, 1e308], 770.0),
            (vec![-3000.0], 1e-300),
            (vec![-3000.0], 1e-3),
        ] {
            let mut d = ok.clone();
            d.phase.coefficients_rad = coeffs;
            d.phase.norm_radius_um = norm;
            let e = d
                .check_phase(p, 770.0, 0.532, DesignFile::MAX_DEFLECTION)
                .unwrap_err()
                .to_string();
            assert!(e.contains("design.json") && e.lines().count() == 1, "{e}");
        }
    }

    /// Regression: layout must read the design stage's own `local_incidence` table, whose rows
    /// beyond the outermost ray have null angles.
    #[test]
    fn reads_the_design_stage_incidence_table() {
        let json = r#"{
            "wavelength_um": 0.532,
            "phase": { "norm_radius_um": 770.0, "coefficients_rad": [-3000.0, 10.0] },
            "local_incidence": { "definition": "x", "step_um": 5.0, "fields_deg": [0.0],
                "rows": [
                    { "radius_um": 0.0, "rays": 3, "max_deg": 8.0, "mean_deg": 4.0 },
                    { "radius_um": 5.0, "rays": 3, "max_deg": 9.0, "mean_deg": 5.0 },
                    { "radius_um": 10.0, "rays": 0, "max_deg": null, "mean_deg": null }
                ] }
        }"#;
        let d: DesignFile = serde_json::from_str(json).unwrap();
        assert_eq!(d.local_incidence.len(), 2);
        assert_eq!(d.mean_angle_deg(2.5), 4.5);
        assert_eq!(d.mean_angle_deg(50.0), 5.0);
    }
}
