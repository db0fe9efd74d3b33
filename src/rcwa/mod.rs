//! Rigorous coupled-wave analysis (RCWA, Fourier modal method) of a 2D-periodic cell with one
//! patterned layer: scattering matrices combined by the Redheffer star product (stable for any
//! thickness), oblique incidence, TE and TM, every diffraction order, and two factorisations of
//! the permittivity (plain Laurent and the normal-vector rule of Schuster et al. 2007, which
//! converges much faster for high-index circular posts).
//!
//! Convention as the crate: `exp(-i omega t)`, fields `exp(+i k z)`, lossy `eps` has Im > 0.

pub mod bessel;
pub mod fourier;
pub mod harmonics;
pub mod layer;
pub mod normal_vector;
pub mod result;
pub mod smatrix;
pub mod solve;

pub use bessel::{bessel_j1, jinc};
pub use harmonics::Harmonics;
pub use result::{PolarisationResult, RcwaResult};
pub use solve::{CellGeometry, CellMedia, Factorisation, Incidence, Pattern, Plan, RcwaOptions};
