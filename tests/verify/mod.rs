//! Verification from the GDS as written: the reader against malformed files, the design rules
//! and phase error on crafted masks (good and deliberately broken), and a fixed-seed mutation
//! stress test of the reader.

mod drc;
mod encoder;
mod mini;
mod reader;
mod stress;
