//! The reference unit cell of the PDK and its translation into RCWA plans: a Si post of
//! height 265 nm on a 220 nm square lattice, embedded in SiO2 whose top lies
//! `cover_above_posts_um` above the posts (`pdk/rules.toml [stack]`), on fused silica; light
//! arrives through the substrate and leaves into air. Two plans: the post layer alone between
//! silica half-spaces ([`CellModel::layer_plan`], what the library tabulates and composes with
//! the cover film, `pdk::exit`) and the whole stack ([`CellModel::plan`], the check).

use crate::error::{Error, Result};
use crate::material::Material;
use crate::pdk::UnitCell;
use crate::rcwa::{CellGeometry, CellMedia, Incidence, Plan, RcwaOptions};
use faer::c64;

/// The unit cell plus its materials.
#[derive(Debug, Clone)]
pub struct CellModel {
    pub cell: UnitCell,
    pub post: Material,
    pub silica: Material,
}

impl CellModel {
    /// The reference cell with post material `post` (key `post_key`).
    pub fn reference(post_key: &str, post: Material, cover_above_posts_um: f64) -> Self {
        let post_height_um = 0.265;
        CellModel {
            cell: UnitCell {
                pitch_um: 0.22,
                post_height_um,
                cover_thickness_um: post_height_um + cover_above_posts_um,
                cover_above_posts_um: Some(cover_above_posts_um),
                post_material: post_key.to_string(),
                substrate_material: "fused_silica_malitson1965".into(),
                cover_material: "fused_silica_malitson1965".into(),
                exit_medium: "air".into(),
            },
            post,
            silica: Material::fused_silica(),
        }
    }

    /// Permittivities at `wavelength_um` (an error naming the material outside its data).
    pub fn media(&self, wavelength_um: f64) -> Result<CellMedia> {
        let post = self.post.permittivity(wavelength_um).map_err(|e| {
            Error::input(
                "--material",
                &self.cell.post_material,
                format!("no data at {wavelength_um} um: {e}"),
            )
        })?;
        let s = self.silica.permittivity(wavelength_um)?;
        Ok(CellMedia {
            substrate: s,
            surround: s,
            post,
            cap: s,
            exit: c64::new(1.0, 0.0),
        })
    }

    /// The RCWA geometry.
    pub fn geometry(&self) -> CellGeometry {
        CellGeometry {
            pitch_um: self.cell.pitch_um,
            layer_thickness_um: self.cell.post_height_um,
            cap_thickness_um: self.cell.cover_thickness_um - self.cell.post_height_um,
        }
    }

    /// The post layer alone between silica half-spaces (no cap, exit = the cover's silica).
    pub fn layer_plan(
        &self,
        wavelength_um: f64,
        angle_deg: f64,
        options: RcwaOptions,
    ) -> Result<Plan> {
        let mut media = self.media(wavelength_um)?;
        media.exit = media.cap;
        Plan::new(
            CellGeometry {
                cap_thickness_um: 0.0,
                ..self.geometry()
            },
            media,
            Incidence {
                wavelength_um,
                theta_rad: angle_deg.to_radians(),
                phi_rad: 0.0,
            },
            options,
        )
    }

    /// The whole stack (posts, cap, exit into air) at `wavelength_um` and substrate angle
    /// `angle_deg` in the x-z plane.
    pub fn plan(&self, wavelength_um: f64, angle_deg: f64, options: RcwaOptions) -> Result<Plan> {
        Plan::new(
            self.geometry(),
            self.media(wavelength_um)?,
            Incidence {
                wavelength_um,
                theta_rad: angle_deg.to_radians(),
                phi_rad: 0.0,
            },
            options,
        )
    }
}

/// Zero-order amplitude normalised so that `|a|^2` is the zero-order power transmission:
/// `a = t0 sqrt(Re q_exit / Re q_substrate)` (TE: `s` component, TM: `p = s x k` component).
pub fn power_amplitude(t0: c64, power: f64) -> c64 {
    let n = t0.norm();
    if n == 0.0 {
        return t0;
    }
    t0 * (power.sqrt() / n)
}
