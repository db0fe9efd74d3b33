//! GDSII stream format, read and written by every stage that touches a mask: one table of
//! record types ([`record_types`]), one 8-byte-real codec ([`real8`]), the caller-set timestamp
//! ([`time`]), the streaming writer ([`write`]) used by layout, and the bounded streaming reader
//! ([`read`]) used by verify, backsim, the fuzz target and the tests.
//!
//! **Invariant:** this module knows the file format only: no PDK, no lattice, no design. The
//! meaning of a polygon (a post, a mark, the aperture) is [`crate::mask`]'s and the stages'.

pub mod read;
pub mod real8;
pub mod record_types;
pub mod time;
pub mod write;

pub use read::{GdsLibrary, Hierarchy, ReadLimits, WalkLimits};
pub use time::GdsTime;
pub use write::{GdsStream, Orient};
