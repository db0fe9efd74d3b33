//! Back-simulation from the masks: a plane wave per field and wavelength through the front
//! aperture and the substrate, the metasurface as each post's complex transmission (local
//! periodic approximation), air gap and cover glass to the pixel plane; PSF, MTF, Strehl,
//! efficiency and USAF contrast per field and wavelength.

pub mod propagate;
