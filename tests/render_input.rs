//! Scenes (a module of `render`): the USAF 1951 target's bar widths measured in the generated
//! image against 1 / (2 lp/mm), `slanted-edge` as `edge`, the shipped photograph, and image
//! files refused by their declared size before any pixel is decoded.

use metafab::render::scene::{Extent, Scene, MAX_SIDE};
use metafab::render::targets::{usaf_bar_px, usaf_layout, usaf_lp_per_mm, USAF_NATIVE_WIDTH_MM};

fn angular() -> Extent {
    Extent::Angular {
        full_width_deg: 40.0,
    }
}

/// CRC-32 (ISO 3309, as PNG's chunks use), bit by bit.
fn crc32(bytes: &[u8]) -> u32 {
    let mut c = !0u32;
    for &b in bytes {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    !c
}

/// A PNG of signature, IHDR declaring `w x h` 8-bit RGB, an empty IDAT (where a decoder's
/// header reading stops) and IEND: a valid header, no pixels.
pub fn png_header(w: u32, h: u32) -> Vec<u8> {
    let chunk = |kind: &[u8], data: &[u8]| {
        let mut v = (data.len() as u32).to_be_bytes().to_vec();
        let mut body = kind.to_vec();
        body.extend_from_slice(data);
        v.extend_from_slice(&body);
        v.extend_from_slice(&crc32(&body).to_be_bytes());
        v
    };
    let mut ihdr = w.to_be_bytes().to_vec();
    ihdr.extend_from_slice(&h.to_be_bytes());
    ihdr.extend_from_slice(&[8, 2, 0, 0, 0]);
    let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
    png.extend(chunk(b"IHDR", &ihdr));
    png.extend(chunk(b"IDAT", &[]));
    png.extend(chunk(b"IEND", &[]));
    png
}

#[test]
fn crc32_matches_the_standard_check_value() {
    // The CRC-32 check value of "123456789" (ISO 3309 / ITU-T V.42).
    assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
}

/// Element (G, E)'s bars measured in the image: along a line through the middle of each set,
/// each bar's pixels sum to its width (area coverage) and neighbouring bars' centroids are two
/// widths apart, against 1 / (2 lp/mm) at the 20 mm native width (lp/mm = 2^(G + (E - 1) / 6)).
#[test]
fn usaf_bar_widths_measured_in_the_image_follow_the_formula() {
    let n = 512;
    let s = Scene::builtin("usaf", n, angular()).unwrap();
    let img: Vec<f64> = s.rgb.iter().map(|p| p[0] as f64).collect();
    let layout = usaf_layout(n).unwrap();
    // Groups 0 to 2 at 512 pixels: group 2 element 6 has 1.80 px bars, group 3's would be 0.90.
    let groups: Vec<i32> = layout.iter().map(|e| e.group).collect();
    assert_eq!(
        (groups[0], *groups.last().unwrap(), layout.len()),
        (0, 2, 18)
    );
    assert!(usaf_bar_px(n, 2, 6) >= 1.0 && usaf_bar_px(n, 3, 6) < 1.0);
    for (g, e) in [(0, 2), (1, 4), (2, 6)] {
        let el = layout
            .iter()
            .find(|x| x.group == g && x.element == e)
            .unwrap();
        // The formula, independently: bar width (mm) = 1 / (2 lp/mm), px per mm = n / 20.
        let lp = 2f64.powf(g as f64 + (e as f64 - 1.0) / 6.0);
        let want = 1.0 / (2.0 * lp) * n as f64 / 20.0;
        assert!((usaf_lp_per_mm(g, e) - lp).abs() < 1e-12);
        assert!(
            (el.bar_px - want).abs() < 1e-12,
            "{g}/{e}: {} vs {want}",
            el.bar_px
        );
        // Vertical bars: the row through the set's middle, from half a gap before to half a gap
        // after (the sets around are 2 widths away).
        let w = want;
        let row = (el.y_px + 2.5 * w) as usize;
        let col = (el.x_px + 2.5 * w) as usize;
        let line: Vec<(f64, f64)> = ((el.x_px - 0.5 * w).floor() as usize
            ..(el.x_px + 5.5 * w).ceil() as usize)
            .map(|x| (x as f64 + 0.5, img[row * n + x]))
            .collect();
        let column: Vec<(f64, f64)> = ((el.y_px - 0.5 * w).floor() as usize
            ..(el.y_px + 5.5 * w).ceil() as usize)
            .map(|y| (y as f64 + 0.5, img[y * n + col + (7.0 * w) as usize]))
            .collect();
        for (what, cut, start) in [
            ("vertical", &line, el.x_px),
            ("horizontal", &column, el.y_px),
        ] {
            let total: f64 = cut.iter().map(|p| p.1).sum();
            assert!(
                (total - 3.0 * w).abs() < 1e-5,
                "{g}/{e} {what}: three bars cover {total} px vs {}",
                3.0 * w
            );
            // Each bar on its own where whole pixels of background part the bars.
            if w > 3.0 {
                let mut bars = Vec::new();
                let mut cur: Option<(f64, f64)> = None;
                for &(x, v) in cut.iter() {
                    if v > 0.0 {
                        let c = cur.get_or_insert((0.0, 0.0));
                        c.0 += v;
                        c.1 += v * x;
                    } else if let Some(c) = cur.take() {
                        bars.push(c);
                    }
                }
                bars.extend(cur);
                assert_eq!(bars.len(), 3, "{g}/{e} {what}");
                for (k, b) in bars.iter().enumerate() {
                    assert!(
                        (b.0 - w).abs() < 1e-5,
                        "{g}/{e} {what} bar {k}: {} vs {w}",
                        b.0
                    );
                    let centre = b.1 / b.0;
                    let want_c = start + (2.0 * k as f64 + 0.5) * w;
                    // Pixel centres weight the partly covered edge pixels: off by under 1 / w.
                    assert!(
                        (centre - want_c).abs() < 1.0 / w,
                        "{g}/{e} {what} bar {k} at {centre} vs {want_c}"
                    );
                }
            }
        }
        // On the object at the native width: lp/mm = n / (2 w 20 mm).
        let lp_mm = n as f64 / (2.0 * w * USAF_NATIVE_WIDTH_MM);
        assert!((lp_mm - lp).abs() < 1e-9 * lp);
    }
    // Below 72 pixels not even group 0's element 6 is resolvable: a one-line error.
    let e = Scene::builtin("usaf", 64, angular())
        .unwrap_err()
        .to_string();
    assert!(e.contains("--scene-pixels") && e.contains("72"), "{e}");
}

#[test]
fn slanted_edge_is_edge_and_the_photograph_loads() {
    let a = Scene::builtin("edge", 64, angular()).unwrap();
    let b = Scene::builtin("slanted-edge", 64, angular()).unwrap();
    assert_eq!(a.rgb, b.rgb);
    assert_eq!(b.name, "builtin:slanted-edge");
    let p = Scene::photo("astronaut", angular()).unwrap();
    assert_eq!(
        (p.width, p.height, p.name.as_str()),
        (256, 256, "photo:astronaut")
    );
    // Linear radiance in [0, 1] and a colour photograph (not grey).
    assert!(p.rgb.iter().flatten().all(|&v| (0.0..=1.0).contains(&v)));
    assert!(p.rgb.iter().any(|c| (c[0] - c[2]).abs() > 0.1));
    let e = Scene::photo("mona-lisa", angular())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("photo:mona-lisa") && e.contains("astronaut"),
        "{e}"
    );
}

/// A file's declared size is refused before decoding: 0 x 0 and 100000 x 100000 headers
/// (the second would be 30 GB decoded), each a one-line error naming the file and the limit.
#[test]
fn image_sizes_are_checked_from_the_header() {
    let dir = crate::util::tempdir();
    for (w, h, needle) in [
        (0u32, 0u32, ""),
        (100_000, 100_000, "100000 x 100000"),
        (MAX_SIDE + 1, 4, "per side"),
    ] {
        let p = dir.path().join(format!("{w}x{h}.png"));
        std::fs::write(&p, png_header(w, h)).unwrap();
        let e = Scene::load(&p, angular()).unwrap_err().to_string();
        assert_eq!(e.lines().count(), 1, "{e}");
        assert!(
            e.contains(&format!("{w}x{h}.png")) && e.contains(needle),
            "{e}"
        );
        if w > 0 {
            assert!(e.contains(&MAX_SIDE.to_string()), "{e}");
        }
    }
}
