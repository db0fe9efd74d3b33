//! Stray light through the aperture face, end to end on the small lens: the mark windows of
//! `mark_design = "window"` are listed by verify with the light they send to the sensor (their
//! clear area, from the GDS as written, against the closed form of the mark geometry), and the
//! default `kerf` design leaves the stop as the face's only clear area. Backsim adds each
//! field's window light to `mtf.json` and to the field's landing map.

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

/// Back-simulate `d/o` (the masks of [`stray`]) at 0 deg and 532 nm; its field record.
fn backsim_first_field(d: &Path) -> serde_json::Value {
    let r = d.join("small.toml");
    let text = std::fs::read_to_string(&r).unwrap();
    let one = d.join("small_one_field.toml");
    let mut t = text.clone();
    // One field, one wavelength in [backsim]: the record is what is checked.
    let b = t.find("\n[backsim]").expect("a [backsim] table");
    // The test lens's short focus reaches past the default margin: the window light, not the
    // PSF, is what is checked.
    t.insert_str(
        b + "\n[backsim]\n".len(),
        "substrate_cut_tolerance = 0.05\n",
    );
    for (key, one) in [
        ("fields_deg = [", "fields_deg = [0.0]"),
        ("wavelengths_um = [", "wavelengths_um = [0.532]"),
    ] {
        let i = b + t[b..].find(key).expect(key);
        let j = i + t[i..].find(']').unwrap() + 1;
        t.replace_range(i..j, one);
    }
    std::fs::write(&one, t).unwrap();
    let pdk = d.join("pdk");
    let out = d.join("o");
    let o = metafab(
        d,
        &[
            "--quiet",
            "backsim",
            one.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--pdk",
            pdk.to_str().unwrap(),
        ],
    );
    assert!(
        o.status.success(),
        "backsim: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("backsim/mtf.json")).unwrap())
            .unwrap();
    m["fields"][0].clone()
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
    // Backsim adds each field's window light to its record and to its landing map.
    let f = backsim_first_field(dir.path());
    let a = &f["aperture_face"];
    assert_eq!(a["clear_areas"], 8, "{a}");
    let (on, ring) = (
        a["sensor_power_vs_stop"].as_f64().unwrap(),
        a["image_circle_power_vs_stop"].as_f64().unwrap(),
    );
    // A collimated field through 8 windows of about 140 stop areas in all: most of it lands
    // on the sensor.
    // All of their light, as a fraction of the stop's, is their area over the stop's.
    let all = a["area_vs_stop"].as_f64().unwrap();
    assert!((all - total / stop_area).abs() < 1e-9 * all, "{a}");
    assert!(on > 0.5 * all && on <= all * (1.0 + 1e-9), "{a}");
    let files: Vec<&str> = f["files"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|v| v.as_str())
        .collect();
    let npy = files
        .iter()
        .find(|n| n.starts_with("psf/clear_areas_"))
        .expect("a clear-area landing map");
    let (shape, clear) =
        metafab::npy::read_npy(dir.path().join("o/backsim").join(npy), 1 << 30).unwrap();
    assert_eq!(shape.len(), 2);
    // The map is in the field's power units (light beyond it in its edge bins): its sum over
    // the stop's power is all of the windows' light that reaches the pixel plane, at least
    // what lands in the image circle and on the sensor.
    let landed: f64 = clear.iter().sum::<f64>() / f["power"]["aperture"].as_f64().unwrap();
    assert!(
        landed >= ring.max(on) * (1.0 - 1e-9) && landed <= all * (1.0 + 1e-9),
        "{landed} {a}"
    );
    for ext in ["png", "svg"] {
        assert!(files
            .iter()
            .any(|n| n.starts_with("psf/landing_") && n.ends_with(ext)));
    }

    // The default: marks in the dicing street, outside the die; the film has no window.
    let dir = tempdir();
    let s = stray(dir.path(), &[]);
    let regions = s["regions"].as_array().unwrap();
    assert_eq!(regions.len(), 1, "{s}");
    let f = backsim_first_field(dir.path());
    assert_eq!(f["aperture_face"]["clear_areas"], 0, "{f}");
    assert!(!f["files"]
        .as_array()
        .unwrap()
        .iter()
        .any(|v| v.as_str().unwrap().starts_with("psf/clear_areas_")));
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
