//! Design recipes (`layouts/*.toml`): the lens system every stage shares, and one options
//! section per stage (each stage's options type lives in its own module). Parsing is strict:
//! unknown keys, missing keys and values out of range are one-line errors naming the file and
//! the key, and nothing is written.

mod system;

pub use system::{ApertureSpec, MetasurfaceSpec, OpticsSpec, SensorSpec, SubstrateSpec, System};

use crate::backsim::BacksimOptions;
use crate::design::DesignOptions;
use crate::error::{Error, Result};
use crate::layout::LayoutOptions;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// A whole recipe file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(from = "RawRecipe", into = "RawRecipe")]
pub struct Recipe {
    /// Design name (used in file names and mask labels).
    pub name: String,
    /// Recipe version string (written into reports and mask labels).
    pub version: String,
    /// The optical system.
    pub system: System,
    /// Options of the lens-design stage.
    pub design: DesignOptions,
    /// Options of the back-simulation stage.
    pub backsim: BacksimOptions,
    /// Options of the layout stage.
    pub layout: LayoutOptions,
}

/// The file's shape: system sections at top level. (`#[serde(flatten)]` would lose the spans
/// that error messages need, so the conversion is written out.)
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRecipe {
    name: String,
    version: String,
    optics: system::OpticsSpec,
    aperture: system::ApertureSpec,
    substrate: system::SubstrateSpec,
    metasurface: system::MetasurfaceSpec,
    sensor: system::SensorSpec,
    #[serde(default)]
    design: DesignOptions,
    #[serde(default)]
    backsim: BacksimOptions,
    layout: LayoutOptions,
}

impl From<RawRecipe> for Recipe {
    fn from(r: RawRecipe) -> Self {
        Recipe {
            name: r.name,
            version: r.version,
            system: System {
                optics: r.optics,
                aperture: r.aperture,
                substrate: r.substrate,
                metasurface: r.metasurface,
                sensor: r.sensor,
            },
            design: r.design,
            backsim: r.backsim,
            layout: r.layout,
        }
    }
}

impl From<Recipe> for RawRecipe {
    fn from(r: Recipe) -> Self {
        RawRecipe {
            name: r.name,
            version: r.version,
            optics: r.system.optics,
            aperture: r.system.aperture,
            substrate: r.system.substrate,
            metasurface: r.system.metasurface,
            sensor: r.system.sensor,
            design: r.design,
            backsim: r.backsim,
            layout: r.layout,
        }
    }
}

/// A recipe together with where it came from.
#[derive(Debug, Clone)]
pub struct LoadedRecipe {
    /// The recipe file.
    pub path: PathBuf,
    /// Its text (hashed by `run` to skip stages whose inputs are unchanged).
    pub text: String,
    /// The parsed, validated recipe.
    pub recipe: Recipe,
}

impl LoadedRecipe {
    /// The file stem (`fisheye140` for `layouts/fisheye140.toml`), the default output folder name.
    pub fn stem(&self) -> String {
        self.path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| self.recipe.name.clone())
    }
}

/// Read, parse and validate a recipe file.
pub fn load(path: impl AsRef<Path>) -> Result<LoadedRecipe> {
    let path = path.as_ref();
    let text = crate::io::read_text(path)?;
    let recipe = parse(&text, path)?;
    Ok(LoadedRecipe {
        path: path.to_path_buf(),
        text,
        recipe,
    })
}

/// Parse and validate recipe text; `path` is used in error messages only.
pub fn parse(text: &str, path: &Path) -> Result<Recipe> {
    let recipe: Recipe = toml::from_str(text).map_err(|e| toml_error(text, path, &e))?;
    recipe.validate(path)?;
    Ok(recipe)
}

/// Turn a TOML/serde error into a one-line input error: the line, the dotted key where it can
/// be recovered from the span (`[section]` header plus the key text), and the message.
pub(crate) fn toml_error(text: &str, path: &Path, e: &toml::de::Error) -> Error {
    let key = match e.span() {
        Some(span) => {
            let start = span.start.min(text.len());
            let line_no = text[..start].matches('\n').count() + 1;
            let line_start = text[..start].rfind('\n').map_or(0, |i| i + 1);
            let line = text[line_start..].lines().next().unwrap_or("").trim();
            let header = |l: &str| {
                let l = l.trim();
                (l.starts_with('[') && !l.starts_with("[["))
                    .then(|| l.trim_matches(['[', ']']).trim().to_string())
            };
            if let Some(h) = header(line) {
                format!("line {line_no}: in [{h}]")
            } else {
                let section = text[..line_start].lines().rev().find_map(header);
                let key = line.split('=').next().unwrap_or("").trim();
                let key = if line.contains('=') && !key.is_empty() {
                    key
                } else {
                    ""
                };
                match (section, key) {
                    (Some(s), k) if !k.is_empty() => format!("line {line_no}: key `{s}.{k}`"),
                    (None, k) if !k.is_empty() => format!("line {line_no}: key `{k}`"),
                    (Some(s), _) => format!("line {line_no}: in [{s}]"),
                    (None, _) => format!("line {line_no}"),
                }
            }
        }
        None => "recipe".to_string(),
    };
    let message = e.message().replace('\n', " ");
    Error::input(path, key, message.trim().to_string())
}

/// Check `lo <= v <= hi` (or the open variants) for a recipe key.
pub(crate) fn check_range(
    file: &Path,
    key: &str,
    v: f64,
    lo: f64,
    hi: f64,
    allowed: &str,
) -> Result<()> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        Err(Error::input(
            file,
            key,
            format!("{v} is out of range (allowed: {allowed})"),
        ))
    }
}

impl Recipe {
    /// Check every value against its allowed range.
    pub fn validate(&self, file: &Path) -> Result<()> {
        if self.name.is_empty()
            || !self
                .name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
        {
            return Err(Error::input(
                file,
                "name",
                format!(
                    "`{}` must be non-empty ASCII letters, digits, `_` or `-`",
                    self.name
                ),
            ));
        }
        self.system.validate(file)?;
        self.design.validate(file, &self.system)?;
        self.layout.validate(file, &self.system)?;
        self.backsim.validate(file, &self.system)?;
        Ok(())
    }
}
