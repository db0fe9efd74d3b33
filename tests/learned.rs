//! The learned restorer's data on the synthetic PSF bank of `restore_model`: the renderer is
//! equivariant under a quarter turn of the scene about the axis (the seed's Eq. 2, which the
//! augmentation rests on); a batch drawn without noise gives the noiseless render's digital
//! numbers exactly, and every augmented draw is a D4 image of the frame; the frame set is
//! reused only while no file has changed. (The noise's mean and variance against the sensor
//! model: `learned::batch`'s unit test.)

use metafab::learned::batch::{d4_source, draw, BatchOptions, IN_CHANNELS};
use metafab::learned::frames;
use metafab::learned::scenes::DeadLeaves;
use metafab::progress::Progress;
use metafab::render::scene::{Extent, Scene};
use metafab::render::{render, RenderOptions};
use rand::SeedableRng;

fn extent() -> Extent {
    Extent::Angular {
        full_width_deg: 36.0,
    }
}

fn leaves(seed: u64) -> Scene {
    DeadLeaves {
        side: 128,
        r_min: 1.0,
        r_max: 30.0,
        ..DeadLeaves::default()
    }
    .scene(seed, extent())
}

fn opts() -> RenderOptions {
    let mut o = RenderOptions::default();
    o.sensor.bits = 16;
    o.stray = false;
    o
}

/// The scene turned by a quarter turn (x, y) -> (m - y, x), as `d4_source` turns frames.
fn turned(s: &Scene) -> Scene {
    let n = s.width;
    let mut t = s.clone();
    for y in 0..n {
        for x in 0..n {
            let (a, b) = d4_source(1, x, y, n);
            t.rgb[y * n + x] = s.rgb[b * n + a];
        }
    }
    t
}

#[test]
fn a_quarter_turn_of_the_scene_turns_the_render() {
    let bank = crate::restore_model::bank();
    let mut o = opts();
    o.sensor.noise = false;
    let s = leaves(11);
    let a = render(&bank, &s, &o, &Progress::hidden()).unwrap();
    let b = render(&bank, &turned(&s), &o, &Progress::hidden()).unwrap();
    let n = a.pixels;
    assert_eq!(n, b.pixels);
    let (mut num, mut den) = (0.0, 0.0);
    for c in 0..3 {
        for y in 0..n {
            for x in 0..n {
                let (sx, sy) = d4_source(1, x, y, n);
                let want = a.linear[c][sy * n + sx];
                num += (b.linear[c][y * n + x] - want).powi(2);
                den += want * want;
            }
        }
    }
    let rel = (num / den).sqrt();
    // The low-rank render interpolates its eigen-PSFs' weights over the field; the turned
    // scene's sources sit on the same grid, so only rounding and the weights' azimuthal
    // interpolation differ.
    assert!(rel < 1e-3, "turned render differs by {rel:e} (relative L2)");
}

#[test]
fn a_noiseless_batch_is_the_noiseless_render_and_every_draw_a_d4_image_of_the_frame() {
    let bank = crate::restore_model::bank();
    let dir = tempfile::tempdir().unwrap();
    let o = opts();
    let scenes = vec![leaves(1)];
    let set = frames::build(&bank, &scenes, &o, dir.path(), &Progress::hidden()).unwrap();
    let n = set.n;
    // The render's own noiseless DN.
    let mut on = o.clone();
    on.sensor.noise = false;
    let cap = render(&bank, &scenes[0], &on, &Progress::hidden()).unwrap();
    assert_eq!(cap.pixels, n);
    let max_dn = 65535.0;
    let dpp = set.frames[0].gain * max_dn / o.sensor.full_well_e;
    let bo = BatchOptions {
        batch: 1,
        patch: n,
        augment: false,
        noise: false,
        exposure: (1.0, 1.0),
    };
    let b = draw(&set, &bo, &mut rand::rngs::StdRng::seed_from_u64(5));
    let pp = n * n;
    let mut checked = 0;
    for c in 0..3 {
        for q in 0..pp {
            if b.mask[q] > 0.0 {
                let flat = set.flat_per_dpp[c][q] as f64 * dpp;
                let dn = b.input[c * pp + q] as f64 * flat;
                assert!(
                    (dn - cap.dn[c][q] as f64).abs() < 1e-3 * dn.max(1.0),
                    "channel {c} pixel {q}: {dn} vs {}",
                    cap.dn[c][q]
                );
                checked += 1;
            }
        }
    }
    assert!(checked > pp, "only {checked} pixels inside the circle");
    // Coordinates: the axis between the two central pixels.
    let x = |q: usize| b.input[3 * pp + q];
    assert!((x(n / 2) + x(n / 2 - 1)).abs() < 1e-6);
    assert_eq!(IN_CHANNELS, 5);

    // Every D4 element on the whole frame: the turned frame's pixel is the source pixel's.
    for g in 0..8 {
        let mut rng = rand::rngs::StdRng::seed_from_u64(100 + g);
        let bo = BatchOptions {
            augment: true,
            ..bo.clone()
        };
        let t = draw(&set, &bo, &mut rng);
        let ideal = &set.frames[0].ideal[0];
        let turned = (0..8).any(|h| {
            (0..pp).all(|q| {
                let (sx, sy) = d4_source(h, q % n, q / n, n);
                t.target[q] == ideal[sy * n + sx]
            })
        });
        assert!(turned, "draw {g} is no D4 image of the frame");
    }
}

#[test]
fn a_frame_set_is_reused_only_while_no_file_changed() {
    let bank = crate::restore_model::bank();
    let dir = tempfile::tempdir().unwrap();
    let o = opts();
    let scenes = vec![leaves(2), leaves(3)];
    let a = frames::build(&bank, &scenes, &o, dir.path(), &Progress::hidden()).unwrap();
    let stamp = |f: &str| {
        std::fs::metadata(dir.path().join(f))
            .unwrap()
            .modified()
            .unwrap()
    };
    let t0 = stamp("1_power.npy");
    // Reused: nothing rewritten.
    let b = frames::build(&bank, &scenes, &o, dir.path(), &Progress::hidden()).unwrap();
    assert_eq!(stamp("1_power.npy"), t0);
    assert_eq!(a.frames[1].power, b.frames[1].power);
    // A tampered file: the set is rendered again and the file restored.
    let p = dir.path().join("1_ideal.npy");
    let mut bytes = std::fs::read(&p).unwrap();
    let k = bytes.len() - 3;
    bytes[k] ^= 0x40;
    std::fs::write(&p, &bytes).unwrap();
    let c = frames::build(&bank, &scenes, &o, dir.path(), &Progress::hidden()).unwrap();
    assert_eq!(c.frames[1].ideal, a.frames[1].ideal);
    // Other scenes: not this set.
    let d = frames::build(&bank, &scenes[..1], &o, dir.path(), &Progress::hidden()).unwrap();
    assert_eq!(d.frames.len(), 1);
}

/// A folder of pairs as a lab would write it: a white field, captures (DN) and truths.
fn write_pairs(dir: &std::path::Path, shift: usize, saturate: bool) {
    let n = 64usize;
    let truth = |x: usize, y: usize| -> f64 {
        let (u, v) = (x as f64 - 30.0, y as f64 - 33.0);
        if u * u + v * v < 100.0 || (x / 8 + y / 8) % 2 == 0 {
            0.8
        } else {
            0.1
        }
    };
    let save = |name: &str, f: &dyn Fn(usize, usize) -> [u8; 3]| {
        let mut img = image::RgbImage::new(n as u32, n as u32);
        for y in 0..n {
            for x in 0..n {
                img.put_pixel(x as u32, y as u32, image::Rgb(f(x, y)));
            }
        }
        img.save(dir.join(name)).unwrap();
    };
    save("white.png", &|_, _| [200, 210, 190]);
    for k in 0..2 {
        save(&format!("p{k}_capture.png"), &|x, y| {
            if saturate && k == 1 {
                return [255, 255, 255];
            }
            let t = truth(x, y);
            [(200.0 * t) as u8, (210.0 * t) as u8, (190.0 * t) as u8]
        });
        let mut data = Vec::new();
        for y in 0..n {
            for x in 0..n {
                let t = truth((x + n - shift) % n, y);
                data.extend_from_slice(&[t, t, t]);
            }
        }
        metafab::npy::write_npy(dir.join(format!("p{k}_truth.npy")), &[n, n, 3], &data).unwrap();
    }
    let m = serde_json::json!({
        "simulated": true, "source": "test", "bits": 8, "white": "white.png",
        "pairs": [{"capture": "p0_capture.png", "truth": "p0_truth.npy"},
                  {"capture": "p1_capture.png", "truth": "p1_truth.npy"}],
    });
    std::fs::write(dir.join("pairs.json"), m.to_string()).unwrap();
}

#[test]
fn measured_pairs_are_flat_fielded_registered_and_refused_in_one_line() {
    use metafab::learned::pairs;
    let d = tempfile::tempdir().unwrap();
    write_pairs(d.path(), 0, false);
    let p = pairs::load(d.path()).unwrap();
    assert_eq!((p.n, p.pairs.len(), p.simulated), (64, 2, true));
    // Flat-fielded: the capture over the white field is the truth to 8-bit rounding.
    let worst = p.pairs[0].input[1]
        .iter()
        .zip(&p.pairs[0].truth[1])
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f32, f32::max);
    assert!(worst < 0.01, "flat-fielded capture vs truth: {worst}");
    assert!(p
        .shifts
        .iter()
        .all(|s| s[0].abs() < 0.2 && s[1].abs() < 0.2));
    // A truth shifted by 3 px, a saturated capture, a wrong bit depth: one line each.
    let refused = |shift, sat, bits: Option<u32>| -> String {
        let d = tempfile::tempdir().unwrap();
        write_pairs(d.path(), shift, sat);
        if let Some(b) = bits {
            let p = d.path().join("pairs.json");
            let t = std::fs::read_to_string(&p)
                .unwrap()
                .replace("\"bits\":8", &format!("\"bits\":{b}"));
            std::fs::write(&p, t).unwrap();
        }
        let e = pairs::load(d.path()).unwrap_err().to_string();
        assert!(!e.contains('\n'), "{e}");
        e
    };
    let e = refused(3, false, None);
    assert!(
        e.contains("p0_truth.npy") && e.contains("shifted by (3.0"),
        "{e}"
    );
    let e = refused(0, true, None);
    assert!(
        e.contains("p1_capture.png") && e.contains("saturation"),
        "{e}"
    );
    let e = refused(0, false, Some(16));
    assert!(e.contains("white.png") && e.contains("bit depth"), "{e}");
}
