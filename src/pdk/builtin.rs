//! The repository's PDK compiled into the binary (`include_str!` at build time, not a path to
//! the build tree), so an installed `metafab` runs from any folder: `rules.toml` and every
//! committed library. A test checks that these are byte for byte the files in `pdk/`.

/// How the built-in PDK is named in reports and error messages.
pub const LABEL: &str = "<built-in pdk>";

/// `pdk/rules.toml`.
pub const RULES: &str = include_str!("../../pdk/rules.toml");

/// `pdk/library_<name>.json`, by name.
pub const LIBRARIES: &[(&str, &str)] = &[
    (
        "si_green2008",
        include_str!("../../pdk/library_si_green2008.json"),
    ),
    (
        "si_lowloss",
        include_str!("../../pdk/library_si_lowloss.json"),
    ),
];

/// The built-in library `name`.
pub fn library(name: &str) -> Option<&'static str> {
    LIBRARIES.iter().find(|(n, _)| *n == name).map(|(_, t)| *t)
}

/// The post materials' data files (`pdk/materials/<file>`) that `pdk::build::materials`
/// names, by file name: what the digital twin's RCWA reads when the PDK is the built-in one.
pub const MATERIALS: &[(&str, &str)] = &[
    (
        "Si_nk_Green-2008.yml",
        include_str!("../../pdk/materials/Si_nk_Green-2008.yml"),
    ),
    (
        "Si_nk_Aspnes.yml",
        include_str!("../../pdk/materials/Si_nk_Aspnes.yml"),
    ),
    (
        "Si_nk_Schinke.yml",
        include_str!("../../pdk/materials/Si_nk_Schinke.yml"),
    ),
    (
        "Si_nk_Franta.yml",
        include_str!("../../pdk/materials/Si_nk_Franta.yml"),
    ),
    (
        "Si_nk_Karaman-20C.yml",
        include_str!("../../pdk/materials/Si_nk_Karaman-20C.yml"),
    ),
];

/// The built-in copy of `pdk/materials/<file>`.
pub fn material(file: &str) -> Option<&'static str> {
    MATERIALS.iter().find(|(n, _)| *n == file).map(|(_, t)| *t)
}
