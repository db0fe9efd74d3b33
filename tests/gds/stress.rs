//! Deterministic stress test of the GDS reader (the stable-toolchain stand-in for the cargo-fuzz
//! target in `fuzz/`): a fixed-seed mutation loop over a seed corpus (the committed
//! `fuzz/corpus/gds_reader/` files plus files crafted here), bounded in iterations and time.
//! Every mutant must parse or fail with a one-line error naming a byte offset; no panic.

use crate::gds::encoder::{Gds, Xf};
use metafab::gds::read::{GdsLibrary, Hierarchy, ReadLimits, WalkLimits};
use std::time::{Duration, Instant};

struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// Seeds crafted in code: hierarchy with SREF/AREF/STRANS/MAG/ANGLE, text-free.
pub fn crafted_seeds() -> Vec<Vec<u8>> {
    let mut out = Vec::new();
    let mut g = Gds::new();
    g.begin_cell("P")
        .polygon(1, &crate::gds::encoder::post_polygon(120.0, 32))
        .end_cell();
    g.begin_cell("Q")
        .sref(
            "P",
            (220, 0),
            Xf {
                reflect: true,
                mag: None,
                angle: Some(90.0),
            },
        )
        .aref("P", (0, 220), 3, 2, (220, 0), (0, 220), Xf::default())
        .aref(
            "P",
            (0, -440),
            2,
            2,
            (220, -220),
            (220, 220),
            Xf {
                reflect: false,
                mag: Some(2.0),
                angle: Some(30.0),
            },
        )
        .end_cell();
    g.begin_cell("TOP")
        .sref("Q", (0, 0), Xf::default())
        .sref(
            "Q",
            (0, 0),
            Xf {
                reflect: false,
                mag: None,
                angle: Some(180.0),
            },
        )
        .polygon(20, &[(0, 0), (10, 0), (10, 10)])
        .end_cell();
    out.push(g.finish());
    out
}

fn corpus() -> Vec<Vec<u8>> {
    let mut seeds = crafted_seeds();
    let dir = crate::util::repo().join("fuzz/corpus/gds_reader");
    if let Ok(rd) = std::fs::read_dir(&dir) {
        let mut files: Vec<_> = rd.filter_map(|e| e.ok()).map(|e| e.path()).collect();
        files.sort();
        for f in files {
            seeds.push(std::fs::read(f).unwrap());
        }
    }
    seeds
}

fn mutate(rng: &mut Rng, src: &[u8], seeds: &[Vec<u8>]) -> Vec<u8> {
    let mut b = src.to_vec();
    for _ in 0..1 + rng.below(4) {
        if b.is_empty() {
            b.push(0);
        }
        match rng.below(9) {
            0 => {
                let k = rng.below(b.len());
                b[k] ^= 1 << rng.below(8);
            }
            1 => {
                let k = rng.below(b.len());
                b[k] = rng.next() as u8;
            }
            2 => {
                let k = rng.below(b.len());
                b.truncate(k);
            }
            3 => {
                let k = rng.below(b.len());
                let n = 1 + rng.below(16);
                b.drain(k..(k + n).min(b.len()));
            }
            4 => {
                let k = rng.below(b.len());
                let v: Vec<u8> = (0..1 + rng.below(16)).map(|_| rng.next() as u8).collect();
                b.splice(k..k, v);
            }
            5 => {
                // Overwrite a record length with something odd, huge or tiny.
                let k = rng.below(b.len() / 2) * 2;
                let v = [0u16, 2, 3, 4, 5, 0xFFFF, 0x8000, rng.next() as u16][rng.below(8)];
                if k + 1 < b.len() {
                    b[k..k + 2].copy_from_slice(&v.to_be_bytes());
                }
            }
            6 => {
                // Large counts: COLROW-like and XY-like values.
                let k = rng.below(b.len());
                let v = [0x7FFFu16, 0x8000, 0xFFFF, 1][rng.below(4)].to_be_bytes();
                for (i, x) in v.iter().enumerate() {
                    if k + i < b.len() {
                        b[k + i] = *x;
                    }
                }
            }
            7 => {
                // Duplicate a chunk (repeated records, cycles of names).
                let k = rng.below(b.len());
                let n = (1 + rng.below(64)).min(b.len() - k);
                let c = b[k..k + n].to_vec();
                let at = rng.below(b.len());
                b.splice(at..at, c);
            }
            _ => {
                // Splice with another seed.
                let o = &seeds[rng.below(seeds.len())];
                let k = rng.below(b.len());
                let j = rng.below(o.len().max(1));
                b.truncate(k);
                b.extend_from_slice(&o[j.min(o.len())..]);
            }
        }
    }
    b
}

/// Parse and walk with tight limits; panics only on a reader bug.
pub fn exercise(data: &[u8]) -> bool {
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
                max_flat_polygons: 1 << 18,
                ..WalkLimits::default()
            };
            if let Ok(h) = Hierarchy::new(&lib, None, &wl) {
                let n = h.walk(
                    &wl,
                    || 0u64,
                    |s, p| {
                        *s += 1;
                        let _ = p.xf.apply((1.0, 1.0));
                    },
                    |a, b| a + b,
                );
                assert_eq!(n, h.flat_polygons());
            }
            true
        }
        Err(e) => {
            assert!(!e.message.contains('\n'), "multi-line error: {}", e.message);
            false
        }
    }
}

#[test]
fn reader_survives_fixed_seed_mutations() {
    for s in &crafted_seeds() {
        assert!(exercise(s), "a crafted seed does not parse");
    }
    // Corpus files (grown by the fuzzer) need not parse, only not panic.
    let seeds = corpus();
    let valid: Vec<Vec<u8>> = seeds.iter().filter(|s| exercise(s)).cloned().collect();
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    let t = Instant::now();
    let (mut n, mut ok) = (0u64, 0u64);
    while n < 100_000 && t.elapsed() < Duration::from_secs(20) {
        // Mostly mutate files that parse (deeper paths), sometimes the fuzzer's invalid ones.
        let src = if rng.below(10) < 7 {
            &valid[rng.below(valid.len())]
        } else {
            &seeds[rng.below(seeds.len())]
        };
        let m = mutate(&mut rng, src, &seeds);
        let r = std::panic::catch_unwind(|| exercise(&m));
        match r {
            Ok(true) => ok += 1,
            Ok(false) => {}
            Err(_) => {
                let p = std::env::temp_dir().join(format!("metafab_gds_crash_{n}.gds"));
                std::fs::write(&p, &m).unwrap();
                panic!("reader panicked on mutant {n} (saved to {})", p.display());
            }
        }
        n += 1;
    }
    eprintln!(
        "gds reader stress: {n} mutants in {:.2} s, {ok} parsed",
        t.elapsed().as_secs_f64()
    );
    assert!(n >= 1000, "too few mutants in the time bound: {n}");
}

/// Writes the seed corpus of the fuzz target (run once: `cargo test --release -- --ignored write_fuzz_corpus`).
#[test]
#[ignore]
fn write_fuzz_corpus() {
    let dir = crate::util::repo().join("fuzz/corpus/gds_reader");
    std::fs::create_dir_all(&dir).unwrap();
    for (k, s) in crafted_seeds().iter().enumerate() {
        std::fs::write(dir.join(format!("crafted_{k}.gds")), s).unwrap();
    }
    let t = crate::util::tempdir();
    let m = crate::verify::mini::Mini {
        symmetric: true,
        ..crate::verify::mini::Mini::default()
    };
    crate::verify::mini::write(t.path(), &m);
    std::fs::copy(
        t.path().join("out/aperture.gds"),
        dir.join("mini_aperture.gds"),
    )
    .unwrap();
    let ms = std::fs::read(t.path().join("out/metasurface.gds")).unwrap();
    std::fs::write(dir.join("mini_metasurface.gds"), &ms).unwrap();
}
