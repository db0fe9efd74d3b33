//! Back-simulation from the masks: a plane wave per field and wavelength through the front
//! aperture and the substrate, the metasurface as each post's complex transmission (local
//! periodic approximation), air gap and cover glass to the pixel plane; PSF, MTF, Strehl,
//! efficiency and USAF contrast per field and wavelength.

pub mod efficiency;
pub mod engine;
pub mod metasurface;
pub mod mtf;
pub mod npy;
pub mod options;
pub mod propagate;
pub mod psf;
pub mod pupil;
pub mod synthetic;
pub mod usaf;

pub use options::BacksimOptions;
