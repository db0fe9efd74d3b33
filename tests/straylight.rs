//! Stray light through the aperture face, end to end on the small lens: the mark windows of
//! `mark_design = "window"` are listed by verify with the light they send to the sensor (their
//! clear area, from the GDS as written, against the closed form of the mark geometry), and the
//! default `kerf` design leaves the stop as the face's only clear area. Backsim adds each
//! field's window light to `mtf.json`.

use crate::layout::{run_layout, run_verify, small_recipe, test_pdk};
use crate::util::{metafab, tempdir};
use std::path::Path;

/// Lay out and verify the small lens in `d/o` with the layout replacements `extra`; return
/// `stray_light.json`.
fn stray(d: &Path, extra: &[(&str, &str)]) -> serde_json::Value {
    test_pdk(d);
    let r = small_recipe(d, extra);
    let out = d.join("o");
    std::fs::create_dir_all(&out).unwrap();
    let mut design = metafab::design::DesignFile::reference_lens(30.0, 22.2, 0.532, 5);
    design.air_gap_um = Some(500.0);
    std::fs::write(
        out.join("design.json"),
        serde_json::to_string(&design).unwrap(),
    )
    .unwrap();
    run_layout(d, &r, &out, &[]);
    let (code, err) = run_verify(d, &r, &out, &d.join("pdk"));
    assert_eq!(code, Some(0), "verify: {err}");
    let md = std::fs::read_to_string(out.join("verify.md")).unwrap();
    assert!(md.contains("## Clear areas of the aperture face"), "{md}");
    serde_json::from_str(&std::fs::read_to_string(out.join("stray_light.json")).unwrap()).unwrap()
}

#[test]
fn mark_windows_are_listed_with_their_light_and_kerf_marks_leave_only_the_stop() {
    let dir = tempdir();
    let s = stray(
        dir.path(),
        &[
            ("mark_design = \"kerf\"", "mark_design = \"window\""),
            (
                "mark_offset_um = [500.0, 500.0]",
                "mark_offset_um = [150.0, 150.0]",
            ),
        ],
    );
    let regions = s["regions"].as_array().unwrap();
    // The stop and, per mark, the ring between the keep-out square (220 um) and the frame
    // (120 um outside, 10 um bars) and the square inside the frame (100 um).
    assert_eq!(regions.len(), 9, "{s}");
    let stop = &regions[0];
    assert!(stop["region"]["is_stop"].as_bool().unwrap());
    let stop_area = stop["region"]["area_um2"].as_f64().unwrap();
    let disc = std::f64::consts::PI * 20.0 * 20.0;
    assert!((stop_area - disc).abs() < 0.02 * disc, "{stop_area}");
    let areas: Vec<f64> = regions[1..]
        .iter()
        .map(|r| r["region"]["area_um2"].as_f64().unwrap())
        .collect();
    let total: f64 = areas.iter().sum();
    // Four marks of 220^2 - (120^2 - 100^2) = 44 000 um^2 clear, less the 30 um flag
    // triangle (450 um^2) in mark 0's ring; the raster's 1 um cells cost a few cells along
    // the flag's diagonal.
    let want = 4.0 * 44_000.0 - 450.0;
    assert!((total - want).abs() < 40.0, "{total} against {want}");
    assert_eq!(
        areas
            .iter()
            .filter(|&&a| (a - 10_000.0).abs() < 1e-9)
            .count(),
        4,
        "{areas:?}"
    );
    for r in &regions[1..] {
        let a = r["region"]["area_um2"].as_f64().unwrap();
        let p = r["power_vs_stop"].as_f64().unwrap();
        assert!((p - a / stop_area).abs() < 1e-12);
        // Most of it reaches the 5.2 x 3.9 mm sensor; none of it is focused.
        let on = r["sensor_power_vs_stop"].as_f64().unwrap();
        assert!(on > 0.5 * p && on <= p + 1e-12, "{r}");
        assert!(r["sensor_fraction_lit"].as_f64().unwrap() > 0.2, "{r}");
    }
    let other = s["other_sensor_power_vs_stop"].as_f64().unwrap();
    assert!(other > 0.5 * want / stop_area, "{other}");
    assert!(s["other_image_circle_vs_stop"].as_f64().unwrap() > 0.0);

    // The default: marks in the dicing street, outside the die; the film has no window.
    let dir = tempdir();
    let s = stray(dir.path(), &[]);
    let regions = s["regions"].as_array().unwrap();
    assert_eq!(regions.len(), 1, "{s}");
    assert!(regions[0]["region"]["is_stop"].as_bool().unwrap());
    assert_eq!(s["other_regions"], 0);
    assert_eq!(s["other_sensor_power_vs_stop"].as_f64(), Some(0.0));
    assert_eq!(s["other_image_circle_vs_stop"].as_f64(), Some(0.0));
    // Printed as 0, not -0 (a float sum of nothing is -0.0).
    for k in ["other_sensor_power_vs_stop", "other_image_circle_vs_stop"] {
        assert!(s[k].as_f64().unwrap().is_sign_positive(), "{k}: {s}");
    }
    let layout: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("o/layout.json")).unwrap())
            .unwrap();
    // Every mark's keep-out lies outside the 600 um die.
    let k = layout["marks"]["half_keepout_dbu"].as_i64().unwrap();
    for m in layout["marks"]["metasurface_face_dbu"].as_array().unwrap() {
        let (x, y) = (m[0].as_i64().unwrap(), m[1].as_i64().unwrap());
        assert!(x.abs() - k >= 300_000 || y.abs() - k >= 300_000, "{m}");
    }
}

#[test]
fn kerf_marks_inside_the_die_are_a_one_line_error() {
    let dir = tempdir();
    let d = dir.path();
    test_pdk(d);
    let r = small_recipe(
        d,
        &[(
            "mark_offset_um = [500.0, 500.0]",
            "mark_offset_um = [150.0, 150.0]",
        )],
    );
    let out = d.join("o");
    std::fs::create_dir_all(&out).unwrap();
    let design = metafab::design::DesignFile::reference_lens(30.0, 22.2, 0.532, 5);
    std::fs::write(
        out.join("design.json"),
        serde_json::to_string(&design).unwrap(),
    )
    .unwrap();
    let pdk = d.join("pdk");
    let o = metafab(
        d,
        &[
            "--quiet",
            "layout",
            r.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--pdk",
            pdk.to_str().unwrap(),
        ],
    );
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(
        err.contains("layout.mark_offset_um") && err.contains("kerf"),
        "{err}"
    );
    assert!(!out.join("aperture.gds").exists());
}
