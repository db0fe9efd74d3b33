//! metafab: from the design of a wide-field-of-view metalens to EBL-ready GDSII masks and the
//! reports that prove those masks will image as designed.
//!
//! # Conventions (written once, here; every module follows them)
//!
//! * **Lengths** in optics code are micrometres (`f64`, suffix `_um` in names and JSON keys).
//!   Wavelengths are micrometres in code (`wavelength_um`); JSON reports may add `_nm` keys.
//! * **Geometry** in layout and verification is integer database units (`i32`/`i64`, suffix
//!   `_dbu`); the database unit comes from the PDK (1 nm for the reference PDK). Floating point
//!   is used only for physics; conversion happens once, at the layout boundary, by integer
//!   arithmetic on the PDK's `dbu_nm`.
//! * **Angles**: radians in code. Field angles are given in degrees in *air* (`angle_deg`,
//!   `half_fov_deg`); an angle inside a medium of index n follows from conservation of the
//!   transverse wave vector, `sin(theta_air) = n sin(theta_medium)`.
//! * **Phase sign**: a monochromatic field is `E(r) exp(-i omega t)`, so a plane wave travelling
//!   towards +z is `exp(+i k z)` and propagation over a distance adds phase `+k n d`. A
//!   metasurface phase `phi(r)` multiplies the field by `exp(+i phi(r))`; a converging lens has
//!   `phi(r)` decreasing with r (e.g. `-k (sqrt(r^2 + f^2) - f)`). Local deflection follows the
//!   generalised Snell's law `n_out s_out = n_in s_in + (lambda / 2 pi) grad phi`.
//! * **Optical axis** is +z, from the front aperture through the substrate to the metasurface and
//!   on to the sensor. Off-axis fields tilt in the x–z plane towards +x: the chief ray of a field
//!   `theta` arrives with direction cosine `s_x = sin(theta)`; with the stop in front of the
//!   lens the chief ray crosses the metasurface at +x and the image also lands at +x, reported
//!   as a positive image height.
//! * **FFT normalisation**: forward transforms are unnormalised, inverse transforms are scaled by
//!   `1/N` by the caller (RustFFT computes neither), so `ifft(fft(x)) = x`. Spectra are in
//!   RustFFT's natural order (zero frequency first) unless a function says it is centred.
//! * **RCWA** (module [`rcwa`]) uses the same `exp(-i omega t)` convention; permittivities of
//!   lossy media have positive imaginary parts, `eps = (n + i k)^2`.
//!
//! # Layout of the crate
//! One pipeline stage per module folder, one concept per file; `ARCHITECTURE.md` has the map and
//! the invariants. Library functions return [`Result`]; only `main.rs` decides exit codes and only
//! the CLI (`cli`) talks to the terminal.

pub mod alloc;
pub mod backsim;
pub mod design;
pub mod error;
pub mod fft2;
pub mod gds;
pub mod input;
pub mod io;
pub mod layout;
pub mod learned;
pub mod mask;
pub mod material;
pub mod npy;
pub mod pdk;
pub mod pipeline;
pub mod plot;
pub mod progress;
pub mod rcwa;
pub mod recipe;
pub mod regress;
pub mod render;
pub mod report;
pub mod restore;
pub mod straylight;
pub mod system;
pub mod tolerance;
pub mod twin;
pub mod verify;

pub use error::{Error, Result};
