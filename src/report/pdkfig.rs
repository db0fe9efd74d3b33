//! The PDK's figures, drawn by the report from the library file the stages recorded (checked
//! against its recorded sha256; the built-in copy when the run used it): phase and transmission
//! against diameter at the design wavelength, against wavelength at normal incidence, and
//! against the incidence angle at the design wavelength.

use super::inputs::s;
use super::page::Image;
use crate::pdk::Library;
use crate::plot::{line_chart_svg, Series};
use num_complex::Complex64;

/// A figure: image, title, definition, source.
pub type Fig = (Image, String, String, String);

/// Load the recorded library, its sha256 checked.
fn load(p: &serde_json::Value) -> Result<(Library, String), String> {
    let file = s(p, &["library_file"]).ok_or("the PDK record names no library file")?;
    let want = s(p, &["library_sha256"]).unwrap_or("");
    let name = s(p, &["library"]).unwrap_or("");
    let (text, src) = match std::fs::read_to_string(file) {
        Ok(t) => (t, file.to_string()),
        Err(_) => match crate::pdk::builtin::library(name) {
            Some(t) => (t.to_string(), format!("built-in library {name}")),
            None => {
                return Err(format!(
                    "{file}: not found, and no built-in library {name:?}"
                ))
            }
        },
    };
    let got = crate::io::sha256_hex(text.as_bytes());
    if got != want {
        return Err(format!(
            "{src}: sha256 {got} is not the {want} the stages recorded: not drawn from another library"
        ));
    }
    let lib = Library::parse(&text, std::path::Path::new(file)).map_err(|e| e.to_string())?;
    Ok((lib, src))
}

/// Phase unwrapped along a sequence.
fn unwrap(ph: &[f64]) -> Vec<f64> {
    let mut out: Vec<f64> = Vec::with_capacity(ph.len());
    let mut off = 0.0f64;
    for (i, &p) in ph.iter().enumerate() {
        if i > 0 {
            let d = p + off - out[i - 1];
            off -= (d / std::f64::consts::TAU).round() * std::f64::consts::TAU;
        }
        out.push(p + off);
    }
    out
}

fn c(v: [f64; 2]) -> Complex64 {
    Complex64::new(v[0], v[1])
}

/// Every PDK figure, or why none can be drawn.
pub fn figures(p: &serde_json::Value) -> Result<Vec<Fig>, String> {
    let (lib, src) = load(p)?;
    let t = &lib.table;
    let w0 = lib.design_wavelength_um;
    let iw = (0..t.wavelengths_um.len())
        .min_by(|&a, &b| {
            (t.wavelengths_um[a] - w0)
                .abs()
                .total_cmp(&(t.wavelengths_um[b] - w0).abs())
        })
        .ok_or("the library has no wavelengths")?;
    let label = |k: usize| format!("post {k}: {:.0} nm", 1e3 * lib.posts[k].diameter_um);
    let mut figs = Vec::new();
    let mut push = |svg: crate::Result<String>, title: &str, def: String| -> Result<(), String> {
        figs.push((
            Image::Svg(svg.map_err(|e| e.to_string())?),
            title.to_string(),
            def,
            format!("{src} (drawn by the report)"),
        ));
        Ok(())
    };
    // Against diameter.
    let mut by_d: Vec<usize> = (0..lib.posts.len()).collect();
    by_d.sort_by(|&a, &b| {
        lib.posts[a]
            .diameter_um
            .total_cmp(&lib.posts[b].diameter_um)
    });
    let ph: Vec<(f64, f64)> = by_d
        .iter()
        .map(|&k| (1e3 * lib.posts[k].diameter_um, lib.posts[k].phase_rad))
        .collect();
    let tr: Vec<(f64, f64)> = by_d
        .iter()
        .map(|&k| (1e3 * lib.posts[k].diameter_um, lib.posts[k].transmission))
        .collect();
    push(
        line_chart_svg(&format!("Library posts at {:.0} nm, normal incidence", 1e3 * w0), "post diameter (nm)", "phase (rad) / transmission", &[Series::line("phase (rad)", ph), Series::line("power transmission", tr)]),
        "PDK: phase and transmission against diameter",
        format!("The {} library posts: zero-order phase (rad) and power transmission of each post's uniform array at the design wavelength {:.0} nm, normal incidence (library `posts`).", lib.posts.len(), 1e3 * w0),
    )?;
    // Against wavelength, normal incidence, TE.
    let wl: Vec<f64> = t.wavelengths_um.iter().map(|w| 1e3 * w).collect();
    let mut phs = Vec::new();
    let mut trs = Vec::new();
    for k in 0..lib.posts.len() {
        let v: Vec<Complex64> = t.te[k].iter().map(|row| c(row[0])).collect();
        let p = unwrap(&v.iter().map(|z| z.arg()).collect::<Vec<_>>());
        phs.push(Series::line(label(k), wl.iter().copied().zip(p).collect()));
        trs.push(Series::line(
            label(k),
            wl.iter()
                .copied()
                .zip(v.iter().map(|z| z.norm_sqr()))
                .collect(),
        ));
    }
    push(line_chart_svg("Phase against wavelength (0 deg, TE)", "wavelength (nm)", "phase (rad, unwrapped)", &phs), "PDK: phase against wavelength", "arg t of each post's uniform array (library `table`, TE, normal incidence), unwrapped along wavelength.".into())?;
    push(
        line_chart_svg(
            "Transmission against wavelength (0 deg, TE)",
            "wavelength (nm)",
            "|t|^2",
            &trs,
        ),
        "PDK: transmission against wavelength",
        "|t|^2 of each post's uniform array (library `table`, TE, normal incidence).".into(),
    )?;
    // Against angle at the design wavelength, TE and TM.
    for (pol, tab) in [("TE", &t.te), ("TM", &t.tm)] {
        let mut phs = Vec::new();
        let mut trs = Vec::new();
        for (k, per_post) in tab.iter().enumerate().take(lib.posts.len()) {
            let v: Vec<Complex64> = per_post[iw].iter().map(|&z| c(z)).collect();
            let p = unwrap(&v.iter().map(|z| z.arg()).collect::<Vec<_>>());
            phs.push(Series::line(
                label(k),
                t.angles_deg.iter().copied().zip(p).collect(),
            ));
            trs.push(Series::line(
                label(k),
                t.angles_deg
                    .iter()
                    .copied()
                    .zip(v.iter().map(|z| z.norm_sqr()))
                    .collect(),
            ));
        }
        let wnm = 1e3 * t.wavelengths_um[iw];
        push(line_chart_svg(&format!("Phase against angle ({wnm:.0} nm, {pol})"), "incidence angle in the substrate (deg)", "phase (rad, unwrapped)", &phs), &format!("PDK: phase against angle ({pol})"), format!("arg t of each post's uniform array against the incidence angle in the substrate (library `table`, {pol}, {wnm:.0} nm), unwrapped along angle."))?;
        push(line_chart_svg(&format!("Transmission against angle ({wnm:.0} nm, {pol})"), "incidence angle in the substrate (deg)", "|t|^2", &trs), &format!("PDK: transmission against angle ({pol})"), format!("|t|^2 of each post's uniform array against the incidence angle in the substrate (library `table`, {pol}, {wnm:.0} nm)."))?;
    }
    Ok(figs)
}
