//! Verification from the GDS as written: reads `metasurface.gds` and `aperture.gds` back with
//! our own reader, walks the hierarchy without flattening, and checks design rules and the
//! phase error against the design. **Invariant:** never uses the in-memory layout.

pub mod gds_read;
