//! A synthetic meta-atom library with the reference PDK's shape (7 posts, 220 nm lattice):
//! ideal equally spaced phases at the design wavelength, a waveguide-like dispersion
//! (phase scaled by lambda_0 / lambda), power transmission 0.95 at normal incidence falling
//! with angle, TE and TM slightly different. Used by the tests and by the benchmark until the
//! RCWA library is merged; never by default.

use crate::pdk::{Library, PostEntry, ResponseTable, UnitCell, LIBRARY_SCHEMA_VERSION};
use std::f64::consts::TAU;

/// Build the synthetic library.
pub fn synthetic_library() -> Library {
    let levels = 7;
    let design = 0.532;
    let wavelengths: Vec<f64> = (0..=13).map(|i| 0.42 + 0.02 * i as f64).collect();
    let angles: Vec<f64> = (0..=9).map(|i| 5.0 * i as f64).collect();
    let table = |tm: bool| -> Vec<Vec<Vec<[f64; 2]>>> {
        (0..levels)
            .map(|k| {
                wavelengths
                    .iter()
                    .map(|&wl| {
                        angles
                            .iter()
                            .map(|&a: &f64| {
                                let s2 = a.to_radians().sin().powi(2);
                                let t2 = 0.95 * (1.0 - if tm { 0.25 } else { 0.35 } * s2);
                                let ph = TAU * k as f64 / levels as f64 * design / wl
                                    + if tm { 0.05 } else { 0.0 } * s2 * k as f64;
                                [t2.sqrt() * ph.cos(), t2.sqrt() * ph.sin()]
                            })
                            .collect()
                    })
                    .collect()
            })
            .collect()
    };
    Library {
        schema_version: LIBRARY_SCHEMA_VERSION,
        material: "synthetic".into(),
        material_source: "synthetic ideal 7-level library (tests/benchmarks only)".into(),
        cell: UnitCell {
            pitch_um: 0.22,
            post_height_um: 0.265,
            cover_thickness_um: 1.0,
            post_material: "synthetic".into(),
            substrate_material: "fused_silica".into(),
            cover_material: "fused_silica".into(),
            exit_medium: "air".into(),
            cover_above_posts_um: None,
        },
        design_wavelength_um: design,
        harmonics: 0,
        posts: (0..levels)
            .map(|k| PostEntry {
                diameter_um: 0.08 + 0.015 * k as f64,
                phase_rad: TAU * k as f64 / levels as f64,
                transmission: 0.95,
                dphase_dd_rad_per_nm: 0.05,
            })
            .collect(),
        table: ResponseTable {
            wavelengths_um: wavelengths.clone(),
            angles_deg: angles.clone(),
            te: table(false),
            tm: table(true),
        },
        layer: None,
        convergence: None,
    }
}

/// An ideal metasurface of `levels` posts on `like`'s lattice: unit amplitude, phase
/// 2 pi k / levels, the same at every wavelength, angle and polarisation (what sampling and
/// quantisation alone allow; no meta-atom is like this).
pub fn ideal_library(levels: usize, like: &Library) -> Library {
    let wavelengths: Vec<f64> = (0..=28).map(|i| 0.2 + 0.1 * i as f64).collect();
    let angles: Vec<f64> = (0..=89).map(|i| i as f64).collect();
    let table: Vec<Vec<Vec<[f64; 2]>>> = (0..levels)
        .map(|k| {
            let ph = TAU * k as f64 / levels as f64;
            vec![vec![[ph.cos(), ph.sin()]; angles.len()]; wavelengths.len()]
        })
        .collect();
    Library {
        schema_version: LIBRARY_SCHEMA_VERSION,
        material: format!("ideal{levels}"),
        material_source: format!(
            "ideal {levels}-level metasurface: unit amplitude, phases 2 pi k / {levels} at every wavelength and angle"
        ),
        cell: like.cell.clone(),
        design_wavelength_um: like.design_wavelength_um,
        harmonics: 0,
        posts: (0..levels)
            .map(|k| PostEntry {
                diameter_um: like.cell.pitch_um * (0.2 + 0.5 * k as f64 / levels as f64),
                phase_rad: TAU * k as f64 / levels as f64,
                transmission: 1.0,
                dphase_dd_rad_per_nm: 0.0,
            })
            .collect(),
        table: ResponseTable {
            wavelengths_um: wavelengths,
            angles_deg: angles,
            te: table.clone(),
            tm: table,
        },
        layer: None,
        convergence: None,
    }
}
