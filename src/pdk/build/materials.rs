//! The post materials a library can be built for, by key: which file in `pdk/materials/` and
//! which modification (a replaced extinction coefficient), with the source text stored in the
//! library. Substrate and cover are fused silica (Malitson 1965) for every key.

use crate::error::{Error, Result};
use crate::material::{load_yml, Material};
use std::path::Path;

/// One selectable post material.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MaterialChoice {
    pub key: &'static str,
    pub file: &'static str,
    /// `Some(k)`: keep the file's n, replace k everywhere.
    pub k_override: Option<f64>,
    pub source: &'static str,
}

/// The known post materials.
pub const MATERIALS: &[MaterialChoice] = &[
    MaterialChoice {
        key: "si_green2008",
        file: "Si_nk_Green-2008.yml",
        k_override: None,
        source: "crystalline Si, 300 K: M. A. Green, Sol. Energ. Mat. Sol. Cells 92, 1305 (2008), refractiveindex.info Si_nk_Green-2008.yml (n and k as tabulated; k = 0.033 at 532 nm)",
    },
    MaterialChoice {
        key: "si_lowloss",
        file: "Si_nk_Green-2008.yml",
        k_override: Some(0.005),
        source: "low-loss Si model: n of crystalline Si from M. A. Green, Sol. Energ. Mat. Sol. Cells 92, 1305 (2008) (Si_nk_Green-2008.yml) with k replaced by 0.005 at every wavelength (assumption, not a measured film: a low-loss Si such as the seed's 'average transmission over 95 %' implies; pdk/materials/README.md measured 0.95 for k = 0.005 in its own stack, while this PDK's stack, which exits into air, gives the 7-post mean in reports/pdk/README.md)",
    },
    MaterialChoice {
        key: "si_lossless",
        file: "Si_nk_Green-2008.yml",
        k_override: Some(0.0),
        source: "idealised lossless Si: n from M. A. Green (2008), k = 0",
    },
    MaterialChoice {
        key: "si_aspnes",
        file: "Si_nk_Aspnes.yml",
        k_override: None,
        source: "crystalline Si: D. E. Aspnes and A. A. Studna, Phys. Rev. B 27, 985 (1983), Si_nk_Aspnes.yml",
    },
    MaterialChoice {
        key: "si_schinke",
        file: "Si_nk_Schinke.yml",
        k_override: None,
        source: "crystalline Si: C. Schinke et al., AIP Advances 5, 067168 (2015), Si_nk_Schinke.yml",
    },
    MaterialChoice {
        key: "asi_franta",
        file: "Si_nk_Franta.yml",
        k_override: None,
        source: "a-Si:H film: D. Franta et al., Thin Solid Films 541, 12 (2013), Si_nk_Franta.yml",
    },
    MaterialChoice {
        key: "asi_karaman",
        file: "Si_nk_Karaman-20C.yml",
        k_override: None,
        source: "a-Si film, 20 C: O. C. Karaman et al., Laser Photonics Rev. e01014 (2025), Si_nk_Karaman-20C.yml",
    },
];

/// Source of the substrate and cover data.
pub const SILICA_SOURCE: &str = "substrate and cover: fused silica, I. H. Malitson, J. Opt. Soc. Am. 55, 1205 (1965) (Sellmeier, SiO2_nk_Malitson.yml); the deposited SiO2 cover is modelled with the same index";

/// Look up a material key.
pub fn choice(key: &str) -> Result<MaterialChoice> {
    MATERIALS
        .iter()
        .find(|m| m.key == key)
        .copied()
        .ok_or_else(|| {
            Error::input(
                "--material",
                key,
                format!(
                    "unknown material (allowed: {})",
                    MATERIALS
                        .iter()
                        .map(|m| m.key)
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            )
        })
}

/// Load the post material of `key` from `materials_dir`.
pub fn load(key: &str, materials_dir: &Path) -> Result<(MaterialChoice, Material)> {
    let c = choice(key)?;
    let m = load_yml(materials_dir.join(c.file))?;
    Ok((c, modified(c, m)))
}

/// The choice's modification of its file's data (a replaced extinction coefficient).
fn modified(c: MaterialChoice, m: Material) -> Material {
    match c.k_override {
        Some(k) => m.with_k(k),
        None => m,
    }
}

/// The post material of `key` for a resolved PDK: from `dir/materials/` when the folder holds
/// the file, else the built-in copy ([`crate::pdk::builtin::MATERIALS`]).
pub fn load_for(key: &str, dir: &Path) -> Result<(MaterialChoice, Material)> {
    let c = choice(key)?;
    let path = dir.join("materials").join(c.file);
    let m = if path.is_file() {
        load_yml(&path)?
    } else {
        let text = crate::pdk::builtin::material(c.file).ok_or_else(|| {
            Error::input(
                &path,
                "material",
                "missing, and not built in (allowed: a PDK folder with materials/)",
            )
        })?;
        crate::material::parse_yml_named(
            text,
            &format!("{} {}", crate::pdk::builtin::LABEL, c.file),
        )?
    };
    Ok((c, modified(c, m)))
}
