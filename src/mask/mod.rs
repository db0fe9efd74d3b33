//! The model every stage shares of posts on the lattice: the square lattice of sites inside the
//! metasurface disc ([`lattice`]), the post polygon drawn for a library diameter
//! ([`post_polygon`]), polygon measures in database units ([`geometry`]), the table of distinct
//! post shapes matched to the library ([`shapes`]), the dense site grid filled by one walk of a
//! GDS hierarchy ([`sites`]), reading a mask file into that grid ([`read`]), and the one trait
//! for "the post at lattice site (i, j)" ([`PostSource`]).
//!
//! Layout fills the lattice from the lookup (design phase -> post); verify and backsim fill it
//! from the GDS as written. **Invariant:** this module never knows the design, a recipe, or
//! which stage is asking; it knows the GDS format (through [`crate::gds`]) and the PDK's
//! library and rules (diameters, vertex counts, layers).

pub mod geometry;
pub mod lattice;
pub mod post_polygon;
pub mod post_source;
pub mod read;
pub mod shapes;
pub mod sites;

pub use lattice::Lattice;
pub use post_polygon::PostPolygon;
pub use post_source::{PostSource, NO_POST};
pub use read::{MaskOptions, MaskPosts};
