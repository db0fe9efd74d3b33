//! A small streaming GDSII encoder: records into caller-owned buffers ([`records`]), exact
//! 8-byte reals ([`real`]), the caller-set timestamp ([`time`]) and a writer that streams
//! buffers to a file while counting and hashing the bytes ([`writer`]).

pub mod real;
pub mod records;
pub mod time;
pub mod writer;

pub use records::Orient;
pub use time::GdsTime;
pub use writer::GdsStream;
