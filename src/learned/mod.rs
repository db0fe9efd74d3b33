//! The learned restorer, trained by the seed's two-stage paradigm: stage 1 ("prior
//! knowledge") on pairs made from the masks' own PSF bank, stage 2 ("data-driven") on measured
//! pairs, or on the digital twin of the fabricated camera where none exist.
//!
//! Data (plain Rust, always built): [`scenes`] generates dead-leaves training scenes;
//! [`frames`] renders them over the whole field through the bank, kept before the sensor's
//! noise, with the ideal image each restores to; [`batch`] cuts patches of frames turned by
//! the lens's symmetries (the seed's Eq. 2) and draws the sensor's noise afresh for each;
//! [`precondition`] is the optional Wiener deconvolution ahead of the network (`train
//! --wiener`), kept beside the weights so inference applies training's filter.
//!
//! The network ([`net`], behind the `learned` cargo feature): burn 0.22 on its `flex` CPU
//! backend, chosen by a measured comparison with candle 0.11 on this network
//! (`reports/learned/README.md`); [`train`] runs Adam with checkpoints and resumes; [`infer`]
//! restores a whole image.
//!
//! Conventions: images are linear, white = 1 (the flat-fielded capture in, the ideal image
//! out, as every restorer in [`crate::restore`]); tensors are `[batch, channels, height,
//! width]`, `f32`, row-major.

pub mod batch;
pub mod frames;
#[cfg(feature = "learned")]
pub mod infer;
#[cfg(feature = "learned")]
pub mod net;
pub mod pairs;
pub mod precondition;
pub mod scenes;
#[cfg(feature = "learned")]
pub mod train;
