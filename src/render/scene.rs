//! Scenes: a user's PNG or JPEG, a shipped photograph ([`super::targets::PHOTOS`]) or a
//! generated target, as linear RGB radiance (sRGB decoded), with the angular extent it covers.
//! A file's declared size is checked before it is decoded. Rows run down, columns right; the capture is shown
//! upright (the sensor's 180 degree image rotation undone, as a camera's readout does), so a
//! scene point at azimuth phi lands at azimuth phi.

use crate::error::{Error, Result};
use std::path::Path;

/// Largest scene side (pixels).
pub const MAX_SIDE: u32 = 8192;

/// How the scene's pixels map to field angles.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Extent {
    /// Equidistant: the scene's width spans `full_width_deg` of field, theta proportional to
    /// the radius from the scene's centre (a scene given as angles, like the lens's own map).
    Angular { full_width_deg: f64 },
    /// A flat object of width `width_mm` at `distance_mm`, perpendicular to the axis:
    /// theta = atan(radius / distance).
    Planar { width_mm: f64, distance_mm: f64 },
}

/// A scene: `width` x `height` linear RGB radiance, row-major.
#[derive(Debug, Clone)]
pub struct Scene {
    pub name: String,
    pub width: usize,
    pub height: usize,
    pub rgb: Vec<[f32; 3]>,
    pub extent: Extent,
}

/// The generated targets (`slanted-edge` is another name for `edge`).
pub const BUILTINS: [&str; 6] = [
    "bars",
    "star",
    "edge",
    "slanted-edge",
    "colour-bars",
    "usaf",
];

/// sRGB decoding to linear (IEC 61966-2-1).
pub fn srgb_to_linear(v: f32) -> f32 {
    if v <= 0.04045 {
        v / 12.92
    } else {
        ((v + 0.055) / 1.055).powf(2.4)
    }
}

/// A file's image error as one line, with what is allowed.
fn bad_image(path: impl AsRef<Path>, e: image::ImageError) -> Error {
    Error::input(path, "image", format!("{e} (allowed: a PNG or JPEG image)"))
}

/// Refuse an image with no pixels or more than [`MAX_SIDE`] a side.
fn check_side(path: &Path, w: u32, h: u32) -> Result<()> {
    if w == 0 || h == 0 || w > MAX_SIDE || h > MAX_SIDE {
        return Err(Error::input(
            path,
            "size",
            format!("{w} x {h} pixels (allowed: 1 to {MAX_SIDE} per side)"),
        ));
    }
    Ok(())
}

impl Scene {
    /// Read a PNG or JPEG: its declared size is checked (1 to [`MAX_SIDE`] pixels a side)
    /// before any pixel is decoded.
    pub fn load(path: &Path, extent: Extent) -> Result<Scene> {
        let unreadable = |e: std::io::Error| {
            Error::input(
                path,
                "image",
                format!("{e} (allowed: a readable PNG or JPEG file)"),
            )
        };
        let open = || {
            if path.is_dir() {
                return Err(Error::input(
                    path,
                    "image",
                    "is a folder (allowed: a PNG or JPEG file)",
                ));
            }
            image::ImageReader::open(path)
                .map_err(unreadable)?
                .with_guessed_format()
                .map_err(unreadable)
        };
        let name = path
            .file_name()
            .map_or("scene".into(), |n| n.to_string_lossy().into());
        let (w, h) = open()?.into_dimensions().map_err(|e| bad_image(path, e))?;
        check_side(path, w, h)?;
        let mut reader = open()?;
        let mut limits = image::Limits::default();
        limits.max_image_width = Some(MAX_SIDE);
        limits.max_image_height = Some(MAX_SIDE);
        reader.limits(limits);
        let img = reader.decode().map_err(|e| bad_image(path, e))?;
        Self::from_image(path, img, name, extent)
    }

    /// A photograph shipped with metafab (one of [`super::targets::PHOTOS`]), at its own size.
    pub fn photo(name: &str, extent: Extent) -> Result<Scene> {
        let bytes = super::targets::photo(name)?;
        let file = format!("photo:{name}");
        let img = image::load_from_memory_with_format(bytes, image::ImageFormat::Png)
            .map_err(|e| bad_image(&file, e))?;
        Self::from_image(Path::new(&file), img, file.clone(), extent)
    }

    fn from_image(
        path: &Path,
        img: image::DynamicImage,
        name: String,
        extent: Extent,
    ) -> Result<Scene> {
        let (w, h) = (img.width(), img.height());
        check_side(path, w, h)?;
        let rgb = img
            .to_rgb32f()
            .pixels()
            .map(|p| {
                [
                    srgb_to_linear(p[0]),
                    srgb_to_linear(p[1]),
                    srgb_to_linear(p[2]),
                ]
            })
            .collect();
        Ok(Scene {
            name,
            width: w as usize,
            height: h as usize,
            rgb,
            extent,
        })
    }

    /// A generated target `name` (one of [`BUILTINS`]) of `side` x `side` pixels.
    pub fn builtin(name: &str, side: usize, extent: Extent) -> Result<Scene> {
        if side > MAX_SIDE as usize {
            return Err(Error::input(
                "--scene-pixels",
                side.to_string(),
                format!("allowed: 8 to {MAX_SIDE} pixels a side"),
            ));
        }
        let n = side.max(8);
        let c = 0.5 * n as f64;
        let grey = |v: f64| [v as f32; 3];
        let px: Box<dyn Fn(usize, usize) -> [f32; 3]> = match name {
            // The seed's black-and-white bar target (Fig. 5d): vertical bars, 16 px period.
            "bars" => Box::new(move |x, _| grey(if (x / 8) % 2 == 0 { 1.0 } else { 0.0 })),
            // Siemens star: 36 cycles.
            "star" => Box::new(move |x, y| {
                let a = (y as f64 + 0.5 - c).atan2(x as f64 + 0.5 - c);
                grey(
                    if (a * 36.0 / std::f64::consts::TAU).rem_euclid(1.0) < 0.5 {
                        1.0
                    } else {
                        0.0
                    },
                )
            }),
            // Slanted edge, 5 deg from vertical, 0.1 to 0.9 (ISO 12233 style).
            "edge" | "slanted-edge" => Box::new(move |x, y| {
                let d = (x as f64 + 0.5 - c) - (y as f64 + 0.5 - c) * 5f64.to_radians().tan();
                grey(if d < 0.0 { 0.1 } else { 0.9 })
            }),
            // Eight vertical colour bars: white, yellow, cyan, green, magenta, red, blue, black.
            // USAF 1951 (render::targets): drawn by area coverage, not pixel by pixel.
            "usaf" => {
                let img = super::targets::usaf(n)?;
                Box::new(move |x, y| [img[y * n + x]; 3])
            }
            "colour-bars" => Box::new(move |x, _| {
                const BARS: [[f32; 3]; 8] = [
                    [1.0, 1.0, 1.0],
                    [1.0, 1.0, 0.0],
                    [0.0, 1.0, 1.0],
                    [0.0, 1.0, 0.0],
                    [1.0, 0.0, 1.0],
                    [1.0, 0.0, 0.0],
                    [0.0, 0.0, 1.0],
                    [0.0, 0.0, 0.0],
                ];
                BARS[(8 * x / n).min(7)]
            }),
            _ => {
                return Err(Error::input(
                    "--scene",
                    format!("builtin:{name}"),
                    format!("unknown target (allowed: {})", BUILTINS.join(", ")),
                ))
            }
        };
        let rgb = (0..n)
            .flat_map(|y| (0..n).map(move |x| (x, y)))
            .map(|(x, y)| px(x, y))
            .collect();
        Ok(Scene {
            name: format!("builtin:{name}"),
            width: n,
            height: n,
            rgb,
            extent,
        })
    }

    /// Field angle (rad) of the direction through scene radius `rho_px` from the centre.
    pub fn theta_of(&self, rho_px: f64) -> f64 {
        match self.extent {
            Extent::Angular { full_width_deg } => {
                rho_px * full_width_deg.to_radians() / self.width as f64
            }
            Extent::Planar {
                width_mm,
                distance_mm,
            } => (rho_px * width_mm / self.width as f64 / distance_mm).atan(),
        }
    }

    /// Scene radius (pixels) of field angle `theta` (rad), the inverse of [`Self::theta_of`].
    pub fn rho_of(&self, theta: f64) -> f64 {
        match self.extent {
            Extent::Angular { full_width_deg } => {
                theta * self.width as f64 / full_width_deg.to_radians()
            }
            Extent::Planar {
                width_mm,
                distance_mm,
            } => theta.tan() * distance_mm * self.width as f64 / width_mm,
        }
    }

    /// The largest field angle the scene covers (its corners), rad.
    pub fn theta_max(&self) -> f64 {
        self.theta_of(0.5 * ((self.width * self.width + self.height * self.height) as f64).sqrt())
    }

    /// Bilinear radiance at scene coordinates (x right, y down, pixel centres at +0.5), zero
    /// outside.
    pub fn sample(&self, x: f64, y: f64) -> [f64; 3] {
        let (fx, fy) = (x - 0.5, y - 0.5);
        let (x0, y0) = (fx.floor(), fy.floor());
        let (tx, ty) = (fx - x0, fy - y0);
        let mut out = [0.0; 3];
        for (dy, wy) in [(0.0, 1.0 - ty), (1.0, ty)] {
            for (dx, wx) in [(0.0, 1.0 - tx), (1.0, tx)] {
                let (ix, iy) = (x0 + dx, y0 + dy);
                if ix < 0.0 || iy < 0.0 || ix >= self.width as f64 || iy >= self.height as f64 {
                    continue;
                }
                let p = self.rgb[iy as usize * self.width + ix as usize];
                for k in 0..3 {
                    out[k] += wx * wy * p[k] as f64;
                }
            }
        }
        out
    }
}
