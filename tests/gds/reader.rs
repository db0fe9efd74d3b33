//! The GDS reader against malformed files: each case is a clear one-line error naming the record
//! or byte offset, never a panic, and bounded memory.

use crate::gds::encoder::{Gds, Xf};
use metafab::gds::read::{GdsLibrary, Hierarchy, ReadLimits, WalkLimits};

fn parse(bytes: &[u8]) -> Result<GdsLibrary, String> {
    GdsLibrary::from_bytes(bytes, &ReadLimits::default())
        .map_err(|e| format!("byte {}: {}", e.offset, e.message))
}

fn hier(bytes: &[u8]) -> Result<u64, String> {
    let lib = parse(bytes)?;
    let h = Hierarchy::new(&lib, None, &WalkLimits::default())
        .map_err(|e| format!("byte {}: {}", e.offset, e.message))?;
    Ok(h.flat_polygons())
}

fn good() -> Vec<u8> {
    let mut g = Gds::new();
    g.begin_cell("P")
        .polygon(1, &[(0, 0), (10, 0), (10, 10), (0, 10)])
        .end_cell();
    g.begin_cell("TOP")
        .sref("P", (100, 0), Xf::default())
        .aref("P", (0, 0), 3, 2, (50, 0), (0, 50), Xf::default())
        .end_cell();
    g.finish()
}

fn one_line(e: &str) {
    assert!(!e.contains('\n'), "multi-line error: {e}");
    assert!(e.starts_with("byte "), "error names no offset: {e}");
}

#[test]
fn good_file_parses_and_counts() {
    assert_eq!(hier(&good()).unwrap(), 7);
}

#[test]
fn truncated_file_names_the_record() {
    let b = good();
    for cut in [3, 10, b.len() / 2, b.len() - 2] {
        let e = hier(&b[..cut]).unwrap_err();
        one_line(&e);
        assert!(e.contains("truncated") || e.contains("end of file"), "{e}");
    }
}

#[test]
fn wrong_record_length() {
    let mut b = good();
    // HEADER record claims length 5 (odd).
    b[1] = 5;
    let e = parse(&b).unwrap_err();
    one_line(&e);
    assert!(e.contains("HEADER") && e.contains("length"), "{e}");
    // XY claiming a huge length: 0xFFFF bytes that are not there.
    let mut g = Gds::new();
    g.begin_cell("TOP");
    g.rec(0x08, 0, &[])
        .rec(0x0D, 2, &[0, 1])
        .rec(0x0E, 2, &[0, 0]);
    g.bytes
        .extend_from_slice(&[0xFF, 0xFC, 0x10, 0x03, 0, 0, 0, 0]);
    let e = parse(&g.bytes).unwrap_err();
    one_line(&e);
    assert!(e.contains("XY") && e.contains("truncated"), "{e}");
}

#[test]
fn unknown_record_type() {
    let mut g = Gds::new();
    g.begin_cell("TOP");
    g.rec(0x77, 0, &[]);
    let e = parse(&g.finish()).unwrap_err();
    one_line(&e);
    assert!(e.contains("unknown record type 0x77"), "{e}");
}

#[test]
fn reference_cycle_is_named() {
    let mut g = Gds::new();
    g.begin_cell("TOP")
        .sref("A", (0, 0), Xf::default())
        .end_cell();
    g.begin_cell("A")
        .sref("B", (0, 0), Xf::default())
        .end_cell();
    g.begin_cell("B")
        .sref("A", (0, 0), Xf::default())
        .end_cell();
    let e = hier(&g.finish()).unwrap_err();
    one_line(&e);
    assert!(e.contains("cycle") && e.contains("A -> B -> A"), "{e}");
}

#[test]
fn missing_cell_is_named() {
    let mut g = Gds::new();
    g.begin_cell("TOP")
        .sref("NOPE", (0, 0), Xf::default())
        .end_cell();
    let e = parse(&g.finish()).unwrap_err();
    one_line(&e);
    assert!(e.contains("missing cell \"NOPE\""), "{e}");
}

#[test]
fn huge_aref_is_refused_before_walking() {
    let mut g = Gds::new();
    g.begin_cell("P")
        .polygon(1, &[(0, 0), (10, 0), (10, 10), (0, 10)])
        .end_cell();
    g.begin_cell("A")
        .aref("P", (0, 0), 32767, 32767, (20, 0), (0, 20), Xf::default())
        .end_cell();
    g.begin_cell("TOP")
        .aref("A", (0, 0), 32767, 32767, (1, 0), (0, 1), Xf::default())
        .end_cell();
    let bytes = g.finish();
    // Per-array limit.
    let e = parse(&bytes).unwrap_err();
    one_line(&e);
    assert!(e.contains("COLROW") && e.contains("exceeds"), "{e}");
    // With the per-array limit lifted, the flat count (saturating) is refused by the walk limit.
    let lim = ReadLimits {
        max_array_instances: u64::MAX,
        ..ReadLimits::default()
    };
    let lib = GdsLibrary::from_bytes(&bytes, &lim).unwrap();
    let e = Hierarchy::new(&lib, None, &WalkLimits::default())
        .err()
        .unwrap();
    assert!(
        e.message.contains("expands to") && e.message.contains("limit"),
        "{}",
        e.message
    );
}

#[test]
fn element_structure_is_strict() {
    // BOUNDARY without DATATYPE.
    let mut g = Gds::new();
    g.begin_cell("TOP");
    g.rec(0x08, 0, &[]).rec(0x0D, 2, &[0, 1]);
    let xy: Vec<u8> = [(0i32, 0i32), (1, 0), (1, 1), (0, 0)]
        .iter()
        .flat_map(|(x, y)| x.to_be_bytes().into_iter().chain(y.to_be_bytes()))
        .collect();
    g.rec(0x10, 3, &xy).rec(0x11, 0, &[]).end_cell();
    let e = parse(&g.finish()).unwrap_err();
    assert!(e.contains("missing DATATYPE"), "{e}");
    // Open polygon.
    let mut g = Gds::new();
    g.begin_cell("TOP");
    g.rec(0x08, 0, &[])
        .rec(0x0D, 2, &[0, 1])
        .rec(0x0E, 2, &[0, 0]);
    let xy: Vec<u8> = [(0i32, 0i32), (1, 0), (1, 1), (0, 1)]
        .iter()
        .flat_map(|(x, y)| x.to_be_bytes().into_iter().chain(y.to_be_bytes()))
        .collect();
    g.rec(0x10, 3, &xy).rec(0x11, 0, &[]).end_cell();
    let e = parse(&g.finish()).unwrap_err();
    assert!(e.contains("not closed"), "{e}");
    // Wrong data type on LAYER.
    let mut g = Gds::new();
    g.begin_cell("TOP");
    g.rec(0x08, 0, &[]).rec(0x0D, 3, &[0, 0, 0, 1]);
    let e = parse(&g.finish()).unwrap_err();
    assert!(e.contains("LAYER: data type 3, expected 2"), "{e}");
    // Cell defined twice; data after ENDLIB.
    let mut g = Gds::new();
    g.begin_cell("TOP").end_cell().begin_cell("TOP").end_cell();
    assert!(parse(&g.finish()).unwrap_err().contains("defined twice"));
    let mut b = good();
    b.extend_from_slice(&[0, 0, 0, 0, 1]);
    assert!(parse(&b).unwrap_err().contains("after ENDLIB"));
    let mut b = good();
    b.extend_from_slice(&[0u8; 2048]);
    assert!(parse(&b).is_ok(), "zero padding after ENDLIB is allowed");
}

#[test]
fn two_top_cells_are_refused() {
    let mut g = Gds::new();
    g.begin_cell("A").end_cell().begin_cell("B").end_cell();
    let e = hier(&g.finish()).unwrap_err();
    assert!(
        e.contains("exactly one top cell") && e.contains("A, B"),
        "{e}"
    );
}

#[test]
fn walk_applies_gds_transform_order_and_aref_lattice() {
    // Child polygon vertex (1, 2); octant-style placement: reflect, rotate 90, at (100, 200),
    // inside an AREF of 2 x 2 with pitch (1000, 0), (0, 1000).
    let mut g = Gds::new();
    g.begin_cell("P")
        .polygon(1, &[(1, 2), (3, 2), (3, 4)])
        .end_cell();
    g.begin_cell("M")
        .sref(
            "P",
            (100, 200),
            Xf {
                reflect: true,
                mag: None,
                angle: Some(90.0),
            },
        )
        .end_cell();
    g.begin_cell("TOP")
        .aref("M", (0, 0), 2, 2, (1000, 0), (0, 1000), Xf::default())
        .end_cell();
    let lib = parse(&g.finish()).unwrap();
    let h = Hierarchy::new(&lib, None, &WalkLimits::default()).unwrap();
    let mut pts = h.walk(
        &WalkLimits::default(),
        Vec::new,
        |v: &mut Vec<(i64, i64)>, p| {
            v.push(
                p.xf.apply_i(lib.cells[p.cell].polygons[p.poly].points[0])
                    .unwrap(),
            )
        },
        |mut a, b| {
            a.extend(b);
            a
        },
    );
    pts.sort();
    // (1, 2) -> reflect (1, -2) -> rot90 (2, 1) -> +(100, 200) = (102, 201), then the lattice.
    assert_eq!(
        pts,
        vec![(102, 201), (102, 1201), (1102, 201), (1102, 1201)]
    );
}

#[test]
fn reader_agrees_with_gds21_on_a_gds21_written_file() {
    use gds21::*;
    let mut lib = GdsLibrary::new("G21");
    let mut p = GdsStruct::new("P");
    p.elems.push(GdsElement::GdsBoundary(GdsBoundary {
        layer: 1,
        datatype: 0,
        xy: vec![
            GdsPoint::new(0, 0),
            GdsPoint::new(30, 0),
            GdsPoint::new(30, 40),
            GdsPoint::new(0, 0),
        ],
        ..Default::default()
    }));
    let mut top = GdsStruct::new("TOP");
    top.elems.push(GdsElement::GdsArrayRef(GdsArrayRef {
        name: "P".into(),
        xy: [
            GdsPoint::new(0, 0),
            GdsPoint::new(300, 0),
            GdsPoint::new(0, 200),
        ],
        cols: 3,
        rows: 2,
        strans: Some(GdsStrans {
            reflected: true,
            abs_mag: false,
            abs_angle: false,
            mag: None,
            angle: Some(270.0),
        }),
        ..Default::default()
    }));
    lib.structs.push(p);
    lib.structs.push(top);
    let dir = crate::util::tempdir();
    let path = dir.path().join("g21.gds");
    lib.save(&path).unwrap();
    let ours = metafab::gds::read::GdsLibrary::read(&path, &ReadLimits::default()).unwrap();
    let h = Hierarchy::new(&ours, None, &WalkLimits::default()).unwrap();
    assert_eq!(h.flat_polygons(), 6);
    let mut pts = h.walk(
        &WalkLimits::default(),
        Vec::new,
        |v: &mut Vec<(i64, i64)>, p| {
            v.push(
                p.xf.apply_i(ours.cells[p.cell].polygons[p.poly].points[2])
                    .unwrap(),
            )
        },
        |mut a, b| {
            a.extend(b);
            a
        },
    );
    pts.sort();
    // (30, 40) -> reflect (30, -40) -> rot270 (-40, -30), then lattice (100 i, 100 j).
    let mut want = vec![];
    for i in 0..3 {
        for j in 0..2 {
            want.push((-40 + 100 * i, -30 + 100 * j));
        }
    }
    want.sort();
    assert_eq!(pts, want);
}
