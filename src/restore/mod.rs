//! Restoration (issue 14, in progress): the restorers that undo the blur of the masks' PSF
//! bank and the image-quality metrics that judge them. Built so far: shift-invariant Wiener
//! deconvolution ([`wiener`]) and Richardson-Lucy
//! with a discrepancy stop ([`rl`]), both regularised and stopped by the sensor's noise model
//! ([`noise`]).

pub mod noise;
pub mod rl;
pub mod wiener;
