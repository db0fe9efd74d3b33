//! Fuzz target: any bytes through the GDSII reader *and* the verifier's placement on the lattice
//! (shape table, count bounds, the walk into the site grid) and its gap and occupancy rules, on
//! a 20 um metasurface of the built-in PDK, with tight limits: a result or a one-line error,
//! never a panic, memory bounded by the limits.

#![no_main]

use libfuzzer_sys::fuzz_target;
use metafab::gds::read::{GdsLibrary, ReadLimits, WalkLimits};
use metafab::mask::read::{place_posts, MaskOptions};
use metafab::mask::sites::Posts;
use metafab::pdk::{resolve, Pdk, PdkSource};
use metafab::verify::drc::{occupancy, spacing, Findings};
use std::path::Path;
use std::sync::OnceLock;

fn pdk() -> &'static Pdk {
    static P: OnceLock<Pdk> = OnceLock::new();
    P.get_or_init(|| resolve::load_from(&PdkSource::BuiltIn, None, "fuzz").expect("built-in PDK"))
}

fuzz_target!(|data: &[u8]| {
    let opts = MaskOptions {
        max_irregular: 4096,
        max_sites: 1 << 16,
        max_other_polygons: 1024,
        max_other_vertices: 1 << 16,
        max_other_placed: 1 << 16,
        read: ReadLimits {
            max_cells: 1 << 12,
            max_total_points: 1 << 20,
            max_total_refs: 1 << 16,
            max_array_instances: 1 << 16,
            ..ReadLimits::default()
        },
        walk: WalkLimits {
            max_flat_polygons: 1 << 20,
            ..WalkLimits::default()
        },
        ..MaskOptions::default()
    };
    let lib = match GdsLibrary::from_bytes(data, &opts.read) {
        Ok(lib) => lib,
        Err(e) => {
            assert!(!e.message.contains('\n'));
            return;
        }
    };
    match place_posts(lib, Path::new("fuzz.gds"), pdk(), 20.0, &opts) {
        Ok(r) => {
            assert!(r.placed.irregular.len() <= opts.max_irregular);
            assert!(r.placed.others.len() <= opts.max_other_polygons);
            let posts = Posts::new(&r.shapes, r.grid, r.placed.irregular);
            let u = spacing::Units { dbu_nm: 1.0 };
            let mut f = Findings::new(10);
            spacing::lattice(&posts, 30.0, 10_000, u, &mut f);
            occupancy::run(&posts, 10_000.0, 1.0, u, &mut f);
        }
        Err(e) => assert!(!e.to_string().contains('\n'), "{e}"),
    }
});
