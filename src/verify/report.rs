//! Reports of the stage: `drc.json`, `phase_error.json` and `verify.md` (numbers, violations by
//! rule with examples, figures with their definitions), all written atomically; and the
//! per-cell table of drawn polygon against library circle.

use super::drc::{RuleEntry, ShapeEntry};
use super::Checked;
use crate::error::Result;
use crate::mask::shapes::{Match, ShapeTable};
use crate::mask::sites::{decode, Posts};
use crate::pdk::Library;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Per-shape table, with instance counts from the grid and the irregular posts.
pub fn shape_entries(
    posts: &Posts,
    shapes: &ShapeTable,
    names: &[String],
    lib: &Library,
    drawn_nm: &[f64],
    dbu_nm: f64,
) -> Vec<ShapeEntry> {
    use rayon::prelude::*;
    let n = shapes.shapes.len();
    let g = &posts.grid;
    let mut counts = (-g.half..=g.half)
        .into_par_iter()
        .fold(
            || vec![0u64; n],
            |mut c, j| {
                for i in -g.half..=g.half {
                    let code = g.get(i, j);
                    if code != 0 {
                        c[decode(code).0 as usize] += 1;
                    }
                }
                c
            },
        )
        .reduce(
            || vec![0u64; n],
            |mut a, b| {
                for (x, y) in a.iter_mut().zip(b) {
                    *x += y;
                }
                a
            },
        );
    for p in &posts.irregular {
        counts[p.shape as usize] += 1;
    }
    shapes
        .shapes
        .iter()
        .enumerate()
        .map(|(k, s)| {
            let nv = s.verts.len();
            let (lp, ld, bias, ae, pe, se, de, ph, nm) = match &s.matched {
                Match::Post(i, e) => {
                    let target_nm = lib.posts[*i].diameter_um * 1000.0;
                    let d = drawn_nm[*i] / dbu_nm;
                    let circle = std::f64::consts::PI * d * d / 4.0;
                    let rbar = s
                        .verts
                        .iter()
                        .map(|v| (v.0 - s.centroid.0).hypot(v.1 - s.centroid.1))
                        .sum::<f64>()
                        / nv as f64;
                    let ideal =
                        nv as f64 / 2.0 * rbar * rbar * (std::f64::consts::TAU / nv as f64).sin();
                    (
                        Some(*i),
                        Some(target_nm),
                        drawn_nm[*i] - target_nm,
                        Some(s.area / circle - 1.0),
                        Some(ideal / circle - 1.0),
                        Some((s.area - ideal) / circle),
                        Some(*e),
                        Some(lib.posts[*i].dphase_dd_rad_per_nm * e),
                        None,
                    )
                }
                Match::None(w) => (
                    None,
                    None,
                    0.0,
                    None,
                    None,
                    None,
                    None,
                    None,
                    Some(w.clone()),
                ),
            };
            ShapeEntry {
                cell: names[s.cell].clone(),
                vertices: nv,
                instances: counts[k],
                diameter_nm: s.diameter_nm,
                library_post: lp,
                library_diameter_nm: ld,
                bias_nm: bias,
                area_error_rel: ae,
                polygon_area_error_rel: pe,
                snapping_area_error_rel: se,
                diameter_error_nm: de,
                phase_error_rad: ph,
                width_nm: s.width.is_finite().then_some(s.width * dbu_nm),
                no_match: nm,
            }
        })
        .collect()
}

fn rule_table(out: &mut String, entries: &[RuleEntry]) {
    let _ = writeln!(
        out,
        "| rule | count | definition | first example |\n| --- | --- | --- | --- |"
    );
    for e in entries {
        let ex = e
            .examples
            .first()
            .map(|v| {
                format!(
                    "({:.3}, {:.3}) um{} measured {:.3} {} limit {:.3}{}",
                    v.position_um[0],
                    v.position_um[1],
                    v.lattice_index
                        .map(|[i, j]| format!(" site ({i}, {j})"))
                        .unwrap_or_default(),
                    v.measured,
                    v.unit,
                    v.limit,
                    if v.note.is_empty() {
                        String::new()
                    } else {
                        format!("; {}", v.note)
                    }
                )
            })
            .unwrap_or_default();
        let _ = writeln!(
            out,
            "| {} | {} | {} | {} |",
            e.rule, e.count, e.definition, ex
        );
    }
}

/// Write `drc.json`, `phase_error.json` (when a design was found), the figures and `verify.md`.
pub fn write(dir: &Path, c: &Checked) -> Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    let drc_path = dir.join(super::DRC_JSON);
    crate::io::write_json(&drc_path, &c.drc)?;
    files.push(drc_path);
    let mut md = String::new();
    let d = &c.drc;
    let _ = writeln!(md, "# Verification from the GDS as written\n");
    let _ = writeln!(md, "Read back from `metasurface.gds` and `aperture.gds` with metafab's own GDSII reader; the hierarchy is walked, never flattened. Result: **{}**.\n", if d.pass { "PASS" } else { "FAIL" });
    let _ = writeln!(
        md,
        "- PDK: `{}` ({}), library `{}` ({}), sha256 `{}`",
        d.pdk.folder, d.pdk.found_by, d.pdk.library, d.pdk.library_file, d.pdk.library_sha256
    );
    let _ = writeln!(md, "- posts checked: {}\n- neighbour search: {} (site offsets {:?}); post pairs measured exactly: {}", d.posts_checked, d.neighbour_search, d.neighbour_offsets, d.exact_pair_checks);
    if let Some(a) = &d.aperture {
        let _ = writeln!(md, "- aperture clear disc: diameter {:.3} um, centre ({:.3}, {:.3}) um in the metasurface frame (file frame ({:.3}, {:.3})), edge deviation {:.3} um over {} rays", a.diameter_um, a.centre_um[0], a.centre_um[1], a.centre_file_um[0], a.centre_file_um[1], a.max_edge_deviation_um, a.rays);
    }
    let _ = writeln!(md, "- alignment marks: {} on the metasurface face, {} on the aperture face (mirrored x -> -x); largest matched offset {:.3} um", d.marks.front_um.len(), d.marks.back_mirrored_um.len(), d.marks.max_offset_um);
    if let Some(v) = &d.verniers {
        match v.pairs.first() {
            Some(p) => {
                let worst = v
                    .pairs
                    .iter()
                    .map(|p| p.reading_um.abs())
                    .fold(0.0, f64::max);
                let _ = writeln!(md, "- overlay verniers: {} pairs ({} on the metasurface face, {} on the aperture face), {} bars at {:.3} / {:.3} um: resolution {:.3} um over +-{:.2} um; largest reading as drawn {:.4} um", v.pairs.len(), v.metasurface_face, v.aperture_face, p.bars, p.pitch_metasurface_um, p.pitch_aperture_um, p.resolution_um, p.range_um, worst);
            }
            None => {
                let _ = writeln!(md, "- overlay verniers: none drawn ({} on the metasurface face, {} on the aperture face)", v.metasurface_face, v.aperture_face);
            }
        }
    }
    let _ = writeln!(md, "\n## Design-rule errors\n\nCounts are exact; `drc.json` keeps at most {} examples per rule (`examples_capped` says when there were more).\n", d.max_examples_per_rule);
    rule_table(&mut md, &d.violations);
    let _ = writeln!(md, "\n## Warnings\n");
    rule_table(&mut md, &d.warnings);
    let _ = writeln!(
        md,
        "\n## Post cells: drawn polygon against the library circle\n"
    );
    if d.shapes.iter().any(|s| s.bias_nm != 0.0) {
        let _ = writeln!(md, "The PDK's rules carry a mask bias (`[bias]`): each post is drawn at its library diameter plus the bias, and the errors below are measured from that drawn diameter, so the bias itself is not an error.\n");
    }
    let _ = writeln!(md, "Area error = drawn area / library circle - 1, split into the polygon part (ideal regular n-gon of the drawn mean vertex radius against the circle) and the snapping part (drawn minus that n-gon, over the circle); phase = dphase/dd x diameter error.\n");
    let _ = writeln!(md, "| cell | vertices | posts | d (nm) | library d (nm) | area err | polygon | snapping | d err (nm) | phase (rad) | width (nm) |\n| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |");
    let o = |v: Option<f64>, p: usize| v.map(|x| format!("{x:.p$}")).unwrap_or_else(|| "-".into());
    for s in &d.shapes {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {:.2} | {} | {} | {} | {} | {} | {} | {} |",
            s.cell,
            s.vertices,
            s.instances,
            s.diameter_nm,
            o(s.library_diameter_nm, 1),
            o(s.area_error_rel, 5),
            o(s.polygon_area_error_rel, 5),
            o(s.snapping_area_error_rel, 5),
            o(s.diameter_error_nm, 2),
            o(s.phase_error_rad, 4),
            o(s.width_nm, 2)
        );
    }
    if let Some(p) = &c.phase {
        let path = dir.join(super::PHASE_JSON);
        crate::io::write_json(&path, p)?;
        files.push(path);
        let _ = writeln!(md, "\n## Phase error\n");
        let _ = writeln!(md, "- RMS {:.4} rad, maximum {:.4} rad over {} posts ({} unmatched, left out)\n- global offset removed: {:.4} rad ({})\n- Marechal Strehl estimate exp(-sigma^2) = {:.4} (sigma = RMS phase error in rad)\n- aliased area fraction (local sampling < 2 posts per 2 pi): {:.4}", p.rms_rad, p.max_rad, p.posts, p.posts_unmatched, p.offset_rad, p.offset_definition, p.marechal_strehl, p.aliased_area_fraction);
        for fig in super::plots::phase_figures(dir, p)? {
            let name = fig.files[0]
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            let _ = writeln!(
                md,
                "\n### {}\n\n![{}]({})\n\n*Definition:* {}",
                fig.title, fig.title, name, fig.definition
            );
            files.extend(fig.files);
        }
    } else {
        let _ = writeln!(md, "\n## Phase error\n\nNot measured: {}.", c.phase_note);
    }
    stray_section(dir, c, &mut md, &mut files)?;
    let _ = writeln!(
        md,
        "\n## Timings (s)\n\n{}",
        serde_json::to_string(&c.timings).unwrap_or_default()
    );
    let md_path = dir.join(super::VERIFY_MD);
    crate::io::write_atomic(&md_path, md.as_bytes())?;
    files.push(md_path);
    Ok(files)
}

/// `stray_light.json`, its figures and the section of `verify.md`: every clear area of the
/// aperture face and the light it sends to the sensor.
fn stray_section(dir: &Path, c: &Checked, md: &mut String, files: &mut Vec<PathBuf>) -> Result<()> {
    let _ = writeln!(
        md,
        "\n## Clear areas of the aperture face and their stray light\n"
    );
    let Some(s) = &c.stray else {
        let _ = writeln!(
            md,
            "Not traced: no `design.json` beside the masks, no `air_gap_um` in it, or no recipe stack given."
        );
        return Ok(());
    };
    let path = dir.join(crate::io::names::STRAY_JSON);
    crate::io::write_json(&path, s)?;
    files.push(path);
    let pct = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{:.2} %", 100.0 * x));
    let _ = writeln!(md, "*Definition:* {}.\n", s.definition);
    let _ = writeln!(md, "| area | centre (um) | clear area (um^2) | power / stop's | on the sensor / stop's | in the image circle / stop's | sensor lit | image circle lit | through the metasurface |\n| --- | --- | --- | --- | --- | --- | --- | --- | --- |");
    for (k, r) in s.regions.iter().enumerate() {
        let _ = writeln!(
            md,
            "| {} | ({:.1}, {:.1}) | {:.0} | {:.3} | {} | {} | {} | {} | {} |",
            if r.region.is_stop {
                "stop".to_string()
            } else {
                format!("{k}")
            },
            r.region.centroid_um[0],
            r.region.centroid_um[1],
            r.region.area_um2,
            r.power_vs_stop,
            pct(r.sensor_power_vs_stop),
            pct(Some(r.image_circle_power_vs_stop)),
            pct(r.sensor_fraction_lit),
            pct(r.image_circle_fraction_lit),
            pct(Some(r.through_metasurface)),
        );
    }
    let _ = writeln!(
        md,
        "\n- clear areas besides the stop: {}; their light on the sensor {} of the stop's; in the image circle (radius {:.0} um) {:.2} % of the stop's light there",
        s.other_regions,
        pct(s.other_sensor_power_vs_stop),
        s.sensor.image_circle_um,
        100.0 * s.other_image_circle_vs_stop
    );
    let stem = dir.join("stray_light");
    for f in super::super::straylight::plots::figures(&stem, s)? {
        let name = f
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        if name.ends_with(".png") {
            let _ = writeln!(md, "\n![{name}]({name})");
        }
        files.push(f);
    }
    Ok(())
}
