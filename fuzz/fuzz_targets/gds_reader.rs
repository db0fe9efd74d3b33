//! Fuzz target: any bytes through metafab's GDSII reader and hierarchy walk must give a result
//! or a one-line error, never a panic, with bounded memory (tight limits).

#![no_main]

use libfuzzer_sys::fuzz_target;
use metafab::gds::read::{GdsLibrary, Hierarchy, ReadLimits, WalkLimits};

fuzz_target!(|data: &[u8]| {
    let limits = ReadLimits {
        max_cells: 1 << 12,
        max_total_points: 1 << 20,
        max_total_refs: 1 << 16,
        max_array_instances: 1 << 16,
        ..ReadLimits::default()
    };
    match GdsLibrary::from_bytes(data, &limits) {
        Ok(lib) => {
            let wl = WalkLimits {
                max_flat_polygons: 1 << 20,
                ..WalkLimits::default()
            };
            if let Ok(h) = Hierarchy::new(&lib, None, &wl) {
                let n = h.walk(&wl, || 0u64, |s, p| {
                    *s += 1;
                    let _ = p.xf.apply((1.0, 1.0));
                }, |a, b| a + b);
                assert_eq!(n, h.flat_polygons());
            }
        }
        Err(e) => assert!(!e.message.contains('\n')),
    }
});
