//! Verification from the GDS as written: the design rules and phase error on crafted masks
//! (good and deliberately broken).

mod drc;
pub mod mini;
