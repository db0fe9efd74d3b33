//! The streaming GDSII writer: records encoded into caller-owned buffers ([`elements`]) and a
//! stream that writes them to a file in order while counting and hashing the bytes
//! ([`writer`]). Reals and timestamps come from [`crate::gds::real8`] and [`crate::gds::time`].

pub mod elements;
pub mod writer;

pub use elements::Orient;
pub use writer::GdsStream;
