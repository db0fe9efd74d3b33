//! The GDSII format module (`metafab::gds`): the reader against malformed and hostile files, a
//! fixed-seed mutation stress test, and an independent encoder (written here, not shared with
//! `src/gds/write`) that the reader, the design-rule tests and the writer's cross-checks use.

pub mod encoder;
mod reader;
mod stress;
