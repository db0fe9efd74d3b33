//! Restoration of what the camera captured (issue 14, in progress): the restorers that undo
//! the blur of the masks' PSF bank and the image-quality metrics ([`metrics`]) that judge a
//! restored or rendered image against its reference. Built so far: shift-invariant Wiener
//! deconvolution ([`wiener`]) and Richardson-Lucy with a discrepancy stop ([`rl`]), both
//! regularised and stopped by the sensor's noise model ([`noise`]).

pub mod metrics;
pub mod noise;
pub mod rl;
pub mod wiener;
