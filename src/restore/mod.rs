//! Restoration of what the camera captured (issue 14): the restorers that undo the blur of the
//! masks' PSF bank and the image-quality metrics ([`metrics`]) that judge a restored or
//! rendered image against its reference.
//!
//! The forward model is the renderer's (`render::model`: the space-variant blur of the scene by
//! the bank's kernels, each wavelength's own, the flat field, the stray light); the restorers
//! ([`methods`]) work on the three channels jointly: the multichannel Wiener, shift-invariant
//! or blended over the renderer's sectors ([`joint`], on [`wiener`]'s single-channel core for
//! its prior), Richardson-Lucy with the joint low-rank forward model ([`lowrank`], [`rl`]) and
//! its total-variation variant, each after the stray light is estimated and subtracted
//! ([`stray`]), regularised and stopped by the sensor's noise model ([`noise`], [`prior`]).

pub mod capture;
pub mod compare;
pub mod joint;
pub mod lowrank;
pub mod methods;
pub mod metrics;
pub mod noise;
pub mod predict;
pub mod prior;
pub mod quality;
pub mod register;
pub mod rl;
pub mod stray;
pub mod wiener;
