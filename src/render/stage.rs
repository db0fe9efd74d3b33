//! The render `metafab run` ends with: the seed's bar target (Fig. 5d) over the whole field of
//! view (its corners at the lens's half field), through the default method with its error
//! estimated at sampled pixels, written to `DIR/render/bars/`.

use super::bank::Bank;
use super::scene::{Extent, Scene};
use super::{render, write, Capture, RenderOptions};
use crate::error::Result;
use crate::progress::Progress;
use crate::system::System;
use std::path::Path;

/// The built-in scene `metafab run` renders.
pub const SCENE: &str = "bars";

/// Pixels sampled for the error estimate.
pub const SAMPLES: usize = 200;

/// Render [`SCENE`] through `dir/backsim/` and write it into `dir/render/bars/`; `None` (and
/// nothing written) when the bank has fewer than two fields or its chief-ray heights do not
/// rise, so no scene can be placed (a test lens simulated at one field).
pub fn run(system: &System, dir: &Path, progress: &Progress) -> Result<Option<Capture>> {
    let bank = Bank::load(&dir.join("backsim"))?;
    if bank
        .psfs
        .iter()
        .any(|row| super::field::HeightCurve::new(row).is_none())
    {
        return Ok(None);
    }
    let half_fov = system
        .optics
        .half_fov_deg
        .min(bank.fields_deg.last().copied().unwrap_or(0.0));
    let scene = Scene::builtin(
        SCENE,
        512,
        Extent::Angular {
            full_width_deg: 2.0 * half_fov / std::f64::consts::SQRT_2,
        },
    )?;
    let opts = RenderOptions {
        pixel_um: system.sensor.pixel_pitch_um,
        estimate_samples: SAMPLES,
        ..RenderOptions::default()
    };
    let cap = render(&bank, &scene, &opts, progress)?;
    write(&cap, opts.sensor.bits, &dir.join("render").join(SCENE))?;
    Ok(Some(cap))
}
