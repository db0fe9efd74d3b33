//! The aperture face as written, read for its clear areas: the polygons of `aperture.gds` on
//! the PDK's film and mark layers (the marks on that face are film too), mirrored into the
//! metasurface face's frame, over the die (the outline layer's bounding box, or the film's where
//! the file has no outline). Verify passes the polygons it has read; backsim reads the file.

use super::{clear_face, ClearFace, PolyUm, StrayOptions};
use crate::error::{Error, Result};
use crate::gds::read::{gds_error, Hierarchy};
use crate::mask::geometry;
use crate::mask::read::{all_polygons, check_other_count, read_mask, MaskOptions};
use crate::mask::sites::OtherPoly;
use crate::pdk::Pdk;
use std::path::Path;

/// The x sign between the faces (`-1` when the PDK writes the aperture face mirrored).
pub fn mirror_x(pdk: &Pdk) -> f64 {
    match pdk.rules.mask.get("aperture_face_mirror").map(|s| s.trim()) {
        Some("x") => -1.0,
        _ => 1.0,
    }
}

/// The clear areas of a face given its polygons (dbu, file frame).
pub fn face(pdk: &Pdk, polys: &[OtherPoly], mirror_x: f64, o: &StrayOptions) -> Result<ClearFace> {
    let layer = |role: &str| -> Result<(i16, i16)> {
        let l = pdk.rules.layer(role)?;
        Ok((l.layer, l.datatype))
    };
    let (film_l, marks_l) = (layer("aperture")?, layer("marks")?);
    let out_l = layer("outline").ok();
    let dbu_um = pdk.rules.dbu_nm as f64 * 1e-3;
    let to_um = |p: &OtherPoly| -> PolyUm {
        p.verts
            .iter()
            .map(|v| (v.0 * dbu_um * mirror_x, v.1 * dbu_um))
            .collect()
    };
    let bbox = |ps: &mut dyn Iterator<Item = &OtherPoly>| {
        ps.fold(None, |acc: Option<[f64; 4]>, p| {
            let b = geometry::bounds(&to_um(p));
            // Mirroring swaps the x bounds.
            let (x0, x1) = (b[0].min(b[2]), b[0].max(b[2]));
            Some(match acc {
                None => [x0, b[1], x1, b[3]],
                Some(a) => [a[0].min(x0), a[1].min(b[1]), a[2].max(x1), a[3].max(b[3])],
            })
        })
    };
    let die = bbox(&mut polys.iter().filter(|p| Some(p.layer) == out_l))
        .or_else(|| bbox(&mut polys.iter().filter(|p| p.layer == film_l)));
    let opaque: Vec<PolyUm> = polys
        .iter()
        .filter(|p| p.layer == film_l || p.layer == marks_l)
        .map(to_um)
        .collect();
    Ok(match die {
        Some(die) => clear_face(die, &opaque, o.cell_um, o.trace_um, o.max_cells),
        None => ClearFace {
            die_um: [0.0; 4],
            cell_um: o.cell_um,
            cells: [0, 0],
            regions: Vec::new(),
        },
    })
}

/// Read `aperture.gds` and find its clear areas.
pub fn read_face(
    path: &Path,
    pdk: &Pdk,
    mask: &MaskOptions,
    o: &StrayOptions,
) -> Result<ClearFace> {
    let lib = read_mask(path, &mask.read, pdk.rules.dbu_nm as f64)?;
    let h = Hierarchy::new(&lib, None, &mask.walk).map_err(|e| gds_error(path, e))?;
    check_other_count(path, h.flat_polygons(), mask)?;
    let (polys, overflow) = all_polygons(&h, mask);
    if overflow > 0 {
        return Err(Error::input(
            path,
            "polygons",
            format!(
                "{} polygons, more than the {} that can be read (MaskOptions::max_other_polygons, max_other_vertices)",
                h.flat_polygons(),
                polys.len()
            ),
        ));
    }
    face(pdk, &polys, mirror_x(pdk), o)
}
