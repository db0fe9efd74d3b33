//! Image-quality metrics of an image against its reference: PSNR ([`psnr`]), SSIM exactly as
//! Wang et al. (2004) define it ([`ssim`]), Michelson contrast of a bar target ([`contrast`]),
//! and colour error as CIEDE2000 ([`ciede2000`]) between CIELAB colours ([`lab`]) of linear
//! sRGB patches ([`patches`]).
//!
//! Every metric reads images through the checked views of [`image`] (a [`Plane`] of one
//! channel, an [`Rgb`] of three), so sizes are checked once and no value is NaN or infinite.
//! Images are row-major, `width` samples a row, linear (irradiance, not gamma-encoded), as
//! `render::Capture::linear` holds them. Every metric is deterministic (fixed summation
//! order, no threads) and returns a one-line [`crate::Error::Input`] on bad input, or a
//! [`crate::Error::Numerical`] where finite values overflow f64 arithmetic, never NaN or
//! infinity.

pub mod ciede2000;
pub mod contrast;
pub mod image;
pub mod lab;
pub mod patches;
pub mod psnr;
pub mod ssim;

pub use image::{Plane, Rgb};
