//! Design recipes (`layouts/*.toml`): the lens system every stage shares ([`crate::system`]),
//! and one options section per stage (each stage's options type lives in its own module). The
//! recipe knows the stages' options; no stage knows the recipe (each takes the system, its own
//! options and an [`Origin`]). Parsing is strict:
//! unknown keys, missing keys and values out of range are one-line errors naming the file and
//! the key, and nothing is written.

use crate::backsim::BacksimOptions;
use crate::design::DesignOptions;
use crate::error::{Error, Result};
use crate::layout::LayoutOptions;
use crate::system::{self, System};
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
    /// Options of `metafab tolerance` (`[tolerance]`; defaults when absent).
    pub tolerance: crate::tolerance::options::ToleranceOptions,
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
    #[serde(default)]
    tolerance: crate::tolerance::options::ToleranceOptions,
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
            tolerance: r.tolerance,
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
            tolerance: r.tolerance,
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
    /// Name, version and file, for the stages.
    pub fn origin(&self) -> system::Origin<'_> {
        system::Origin {
            name: &self.recipe.name,
            version: &self.recipe.version,
            file: &self.path,
        }
    }

    /// The PDK request of a command: its `--pdk` / `--library` overrides over this recipe's
    /// `[layout] pdk_dir` and `library` ([`crate::pdk::resolve`] decides).
    pub fn pdk_request(
        &self,
        cli_dir: Option<PathBuf>,
        cli_library: Option<String>,
    ) -> crate::pdk::PdkRequest {
        crate::pdk::PdkRequest {
            cli_dir,
            cli_library,
            recipe_file: Some(self.path.clone()),
            recipe_dir: self.recipe.layout.pdk_dir.clone(),
            recipe_library: self.recipe.layout.library.clone(),
        }
    }

    /// The PDK this recipe resolves to under a command's overrides.
    pub fn resolve_pdk(
        &self,
        cli_dir: Option<PathBuf>,
        cli_library: Option<String>,
    ) -> Result<crate::pdk::Pdk> {
        crate::pdk::resolve(&self.pdk_request(cli_dir, cli_library))
    }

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
    let recipe: Recipe =
        toml::from_str(text).map_err(|e| crate::input::toml_error(text, path, &e))?;
    recipe.validate(path)?;
    Ok(recipe)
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
        // The fields against the lens's field of view are checked when `metafab tolerance`
        // runs: the defaults (0, 40, 70 deg) need not fit every recipe that never runs it.
        self.tolerance.validate(file, f64::INFINITY)?;
        Ok(())
    }
}
