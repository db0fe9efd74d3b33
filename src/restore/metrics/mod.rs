//! Image-quality metrics of an image against its reference: PSNR ([`psnr`]), SSIM exactly as
//! Wang et al. (2004) define it ([`ssim`]), Michelson contrast of a bar target ([`contrast`]),
//! colour error as CIEDE2000 ([`ciede2000`]) between CIELAB colours ([`lab`]) of linear sRGB
//! patches ([`patches`]), and the MTF of the image itself, from a slanted edge as ISO 12233's
//! e-SFR ([`edge_mtf`]) or from a Siemens star's fundamental per radius ([`star_mtf`]).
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
pub mod edge_mtf;
pub mod image;
pub mod lab;
pub mod patches;
pub mod psnr;
pub mod ssim;
pub mod star_mtf;

pub use image::{Plane, Rgb};
