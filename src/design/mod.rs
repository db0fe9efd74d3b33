//! Lens design stage: real-ray tracing of the aperture / substrate / metasurface / cover-glass
//! system and optimisation of an even polynomial phase (and optionally the air gap) for minimum
//! RMS spot radius over the field of view.

mod options;
mod phase;

pub use options::DesignOptions;
pub use phase::EvenPhase;
