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
    write_pairs_blurred(dir, shift, saturate, 0)
}

/// [`write_pairs`] with each capture a `2 r + 1` box blur of its truth.
fn write_pairs_blurred(dir: &std::path::Path, shift: usize, saturate: bool, r: usize) {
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
            let ri = r as isize;
            let mut t = 0.0;
            for dy in -ri..=ri {
                for dx in -ri..=ri {
                    let xx = (x as isize + dx).clamp(0, n as isize - 1) as usize;
                    let yy = (y as isize + dy).clamp(0, n as isize - 1) as usize;
                    t += truth(xx, yy);
                }
            }
            let t = t / ((2 * r + 1) * (2 * r + 1)) as f64;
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

/// The network and its training (feature `learned`).
#[cfg(feature = "learned")]
mod net {
    use super::write_pairs_blurred;
    use metafab::learned::net::{Net, NetConfig};
    use metafab::learned::train::{device, load_net, train, Data, TrainOptions};
    use metafab::learned::{infer, pairs};
    use metafab::progress::Progress;

    fn tiny(steps: usize, seed: u64) -> TrainOptions {
        TrainOptions {
            net: NetConfig {
                width: 4,
                attention: true,
            },
            steps,
            batch: 1,
            patch: 64,
            lr: 5e-3,
            seed,
            checkpoint_every: 2,
            augment: false,
            exposure: (1.0, 1.0),
            precondition: false,
            ssim_weight: 0.0,
        }
    }

    fn blurred_pair() -> (tempfile::TempDir, pairs::Pairs) {
        let d = tempfile::tempdir().unwrap();
        write_pairs_blurred(d.path(), 0, false, 2);
        let p = pairs::load(d.path()).unwrap();
        (d, p)
    }

    #[test]
    fn a_tiny_network_overfits_one_pair() {
        let (_d, p) = blurred_pair();
        let run = tempfile::tempdir().unwrap();
        let o = TrainOptions {
            checkpoint_every: 1000,
            ..tiny(300, 1)
        };
        let r = train(
            &Data::Pairs(&p),
            "one pair",
            &o,
            run.path(),
            None,
            &Progress::hidden(),
        )
        .unwrap();
        let l = &r.state.losses;
        let (first, last) = (l[0].1, l.last().unwrap().1);
        assert!(last < 0.1 * first, "loss {first} -> {last} in 300 steps");
    }

    #[test]
    fn training_is_deterministic_resumable_and_weights_reload_bit_for_bit() {
        let (_d, p) = blurred_pair();
        let (a, b, c) = (
            tempfile::tempdir().unwrap(),
            tempfile::tempdir().unwrap(),
            tempfile::tempdir().unwrap(),
        );
        let data = Data::Pairs(&p);
        let h = Progress::hidden();
        train(&data, "pair", &tiny(6, 3), a.path(), None, &h).unwrap();
        train(&data, "pair", &tiny(6, 3), b.path(), None, &h).unwrap();
        // Compared by what the weights do (the files also carry burn's parameter ids, new
        // each run): the restored image, bit for bit.
        let dev = device();
        let cfg = tiny(1, 3).net;
        let x = &p.pairs[0].input;
        let out = |d: &tempfile::TempDir| -> Vec<u32> {
            let net = load_net(&d.path().join("weights.bpk"), &cfg, &dev).unwrap();
            infer::restore_image(&net, x, p.n, &dev)
                .iter()
                .flatten()
                .map(|v| v.to_bits())
                .collect()
        };
        let y1 = out(&a);
        assert_eq!(y1, out(&a), "weights reloaded twice restore differently");
        assert_eq!(y1, out(&b), "two runs of one seed differ");
        // Killed after 2 steps (the checkpoint), started again: the same weights at 6.
        train(&data, "pair", &tiny(2, 3), c.path(), None, &h).unwrap();
        let r = train(&data, "pair", &tiny(6, 3), c.path(), None, &h).unwrap();
        assert_eq!(r.resumed_from, Some(2));
        assert_eq!(
            y1,
            out(&c),
            "a resumed run differs from an uninterrupted one"
        );
        // Another seed: other weights.
        let e = tempfile::tempdir().unwrap();
        train(&data, "pair", &tiny(6, 4), e.path(), None, &h).unwrap();
        assert_ne!(y1, out(&e));
        let fresh: Vec<u32> = infer::restore_image(&Net::new(&cfg, &dev), x, p.n, &dev)
            .iter()
            .flatten()
            .map(|v| v.to_bits())
            .collect();
        assert_ne!(y1, fresh);
    }

    /// Through the Wiener preconditioner: the filter is kept beside the weights, the run is
    /// deterministic, a checkpoint made with another filter is not resumed, and the options
    /// must say a filter is given.
    #[test]
    fn a_preconditioned_run_keeps_its_filter_and_resumes_only_with_it() {
        use metafab::learned::precondition::{Precondition, Spec};
        use metafab::learned::train::train_with;
        let (_d, p) = blurred_pair();
        let spec = |nv: f64| {
            let k: Vec<f64> = [1.0, 2.0, 1.0, 2.0, 4.0, 2.0, 1.0, 2.0, 1.0]
                .iter()
                .map(|v| v / 16.0)
                .collect();
            Precondition::new(Spec {
                side: 3,
                kernels: [k.clone(), k.clone(), k],
                noise_var: [nv; 3],
                amplitude: [1e-3; 3],
                f0: 1.0 / 64.0,
                source: "test".into(),
            })
            .unwrap()
        };
        let (pa, pb) = (spec(1e-4), spec(1e-2));
        let o = TrainOptions {
            precondition: true,
            ..tiny(4, 3)
        };
        let data = Data::Pairs(&p);
        let h = Progress::hidden();
        let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
        let ra = train_with(&data, Some(&pa), "pair", &o, a.path(), None, &h).unwrap();
        let rb = train_with(&data, Some(&pa), "pair", &o, b.path(), None, &h).unwrap();
        assert_eq!(Precondition::load(a.path()).unwrap().spec, pa.spec);
        // The loss of every step, bit for bit (the weights' files carry burn's parameter ids,
        // new each run).
        let bits = |r: &metafab::learned::train::TrainReport| -> Vec<u32> {
            r.state.losses.iter().map(|l| l.1.to_bits()).collect()
        };
        assert_eq!(
            bits(&ra),
            bits(&rb),
            "two preconditioned runs of one seed differ"
        );
        // The filter reaches the network: the same run without it has other losses.
        let c = tempfile::tempdir().unwrap();
        let rc = train(&data, "pair", &tiny(4, 3), c.path(), None, &h).unwrap();
        assert_ne!(bits(&ra), bits(&rc), "the preconditioner changed nothing");
        // Another filter: started afresh, and its filter written.
        let o6 = TrainOptions {
            steps: 6,
            ..o.clone()
        };
        let r = train_with(&data, Some(&pb), "pair", &o6, a.path(), None, &h).unwrap();
        assert_eq!(r.resumed_from, None);
        assert_eq!(Precondition::load(a.path()).unwrap().spec, pb.spec);
        // The same filter: resumed.
        let r = train_with(&data, Some(&pa), "pair", &o6, b.path(), None, &h).unwrap();
        assert_eq!(r.resumed_from, Some(4));
        // The options and the filter disagree: a one-line error.
        let e = train_with(&data, None, "pair", &o, a.path(), None, &h)
            .unwrap_err()
            .to_string();
        assert!(e.contains("precondition") && !e.contains('\n'), "{e}");
    }

    /// The structural term against SSIM's closed form: 0 for identical images; for uniform
    /// images of levels a and b, 1 - (2ab + C1) / (a^2 + b^2 + C1) (the variances vanish and
    /// the contrast-structure factor is C2 / C2, up to f32 rounding); windows leaving the mask
    /// do not count.
    #[test]
    fn the_ssim_term_meets_its_closed_form() {
        use burn::prelude::*;
        use metafab::learned::train::ssim_loss;
        let d = device();
        let p = 16;
        let img = |f: &dyn Fn(usize) -> f32, c: usize| -> Tensor<4> {
            let v: Vec<f32> = (0..c * p * p).map(f).collect();
            Tensor::from_data(TensorData::new(v, [1, c, p, p]), &d)
        };
        let ones = img(&|_| 1.0, 1);
        let t = img(&|i| 0.2 + 0.6 * ((i * 7919) % 13) as f32 / 13.0, 3);
        let same: f32 = ssim_loss(t.clone(), t.clone(), ones.clone()).into_scalar();
        assert!(same.abs() < 1e-5, "identical: {same}");
        let (a, b) = (0.3f32, 0.5f32);
        let want = 1.0 - (2.0 * a * b + 1e-4) / (a * a + b * b + 1e-4);
        let got: f32 = ssim_loss(img(&|_| a, 3), img(&|_| b, 3), ones).into_scalar();
        // To 3e-4: the variances are E[x^2] - mu^2 in f32 over 49 samples, which leaves
        // residues near 1e-7 against C2 = 9e-4.
        assert!((got - want).abs() < 3e-4, "uniform: {got} vs {want}");
        // Not the identical images' 0: the closed form is what is met.
        assert!(want > 0.1);
        // Half the patch masked off, and the other half identical: still 0.
        let half = img(&|i| if i % p < p / 2 { 1.0 } else { 0.0 }, 1);
        let y = img(
            &|i| {
                if i % p < p / 2 {
                    0.2 + 0.6 * ((i * 7919) % 13) as f32 / 13.0
                } else {
                    0.9
                }
            },
            3,
        );
        let masked: f32 = ssim_loss(y, t, half).into_scalar();
        assert!(masked.abs() < 1e-5, "masked: {masked}");
    }

    #[test]
    fn weights_of_another_shape_are_a_one_line_error() {
        let (_d, p) = blurred_pair();
        let a = tempfile::tempdir().unwrap();
        train(
            &Data::Pairs(&p),
            "pair",
            &tiny(1, 1),
            a.path(),
            None,
            &Progress::hidden(),
        )
        .unwrap();
        let w = a.path().join("weights.bpk");
        for cfg in [
            NetConfig {
                width: 8,
                attention: true,
            },
            NetConfig {
                width: 4,
                attention: false,
            },
        ] {
            let e = load_net(&w, &cfg, &device())
                .expect_err("loaded weights of another shape")
                .to_string();
            assert!(!e.contains('\n') && e.contains("weights.bpk"), "{e}");
        }
        let e = load_net(&a.path().join("none.bpk"), &NetConfig::default(), &device())
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("not found"), "{e}");
    }
}
