//! Layout stage: the lookup (target phase at each lattice site -> library post) and the masks,
//! streamed as GDSII by our own encoder: `metasurface.gds` (posts in an 8-fold hierarchy with
//! arrays, or flat), `aperture.gds` (the opaque film with the clear disc, mirrored as the PDK
//! says), alignment marks, keep-outs, die outline and polygon labels on both faces, a KLayout
//! `masks.lyp`, and `layout.json`. Geometry is integer database units throughout; micrometres
//! from the recipe, PDK and design are converted once, here, by integer arithmetic on `dbu_nm`.

pub mod aperture;
pub mod font;

pub mod lattice;
pub mod lookup;
pub mod lyp;
pub mod marks;
pub mod metasurface;
mod options;
mod prepare;
pub mod report;

pub use options::{LayoutOptions, LookupRule, MarkDesign, Symmetry};
pub use prepare::{prepare, Prepared};

use crate::error::Result;
use crate::gds::write::elements as records;
use crate::gds::GdsStream;
use crate::mask::post_polygon::PostPolygon;
use crate::pdk::LayerSpec;
use crate::pdk::Pdk;
use crate::progress::Progress;
use crate::system::{Origin, System};
use marks::{mirror_x, rect, Poly};
use metasurface::{LayerPoly, MetasurfaceJob};
use prepare::layer;
use report::*;
use std::path::PathBuf;
use std::time::Instant;

/// File names read and written ([`crate::io::names`]).
pub use crate::io::names::{APERTURE_GDS, LAYOUT_JSON as REPORT_JSON, LYP, METASURFACE_GDS};

/// Where the inputs come from and where outputs go (CLI overrides of the recipe).
#[derive(Debug, Clone, Default)]
pub struct LayoutInputs {
    /// Output folder (also where `design.json` is read by default).
    pub out_dir: PathBuf,
    /// `design.json` to read instead of `out_dir/design.json`.
    pub design: Option<PathBuf>,
    /// Timestamp instead of the recipe's (`YYYY-MM-DDTHH:MM:SS`).
    pub timestamp: Option<String>,
}

/// Micrometres to database units: to integer nanometres, then integer rounding division by
/// `dbu_nm` (half away from zero).
pub fn um_to_dbu(um: f64, dbu_nm: u32) -> i64 {
    let nm = (um * 1000.0).round() as i64;
    let d = dbu_nm as i64;
    if nm >= 0 {
        (nm + d / 2) / d
    } else {
        -((-nm + d / 2) / d)
    }
}

fn on(l: &LayerSpec, polys: Vec<Poly>) -> Vec<LayerPoly> {
    polys
        .into_iter()
        .map(|poly| LayerPoly {
            layer: l.layer,
            datatype: l.datatype,
            poly,
        })
        .collect()
}

fn gds_name(s: &str) -> String {
    let mut n: String = s
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' {
                c.to_ascii_uppercase()
            } else {
                '_'
            }
        })
        .collect();
    n.truncate(20);
    n
}

/// How the film's holes are drawn, for the report.
fn film_holes(windows: bool) -> &'static str {
    if windows {
        "mark windows cut in by keyholes; merged: die square with the disc and four windows as holes"
    } else {
        "no windows (the marks are in the dicing street); merged: die square with the disc as its one hole"
    }
}

/// Run the layout stage: check inputs, write the masks, the `.lyp` and `layout.json`.
pub fn run(
    system: &System,
    opts: &LayoutOptions,
    origin: &Origin,
    pdk: &Pdk,
    inputs: &LayoutInputs,
    progress: &Progress,
) -> Result<LayoutReport> {
    let start = Instant::now();
    let prep = prepare(system, opts, origin, pdk, inputs)?;
    let rules = &prep.pdk.rules;
    let dbu_nm = rules.dbu_nm;
    let (hx, hy) = prep.half_die_dbu;
    let l_posts = layer(&prep.pdk, "posts")?;
    let l_ap = layer(&prep.pdk, "aperture")?;
    let l_marks = layer(&prep.pdk, "marks")?;
    let l_keep = layer(&prep.pdk, "keepout")?;
    let l_out = layer(&prep.pdk, "outline")?;
    let l_lab = layer(&prep.pdk, "labels")?;
    let name = gds_name(origin.name);
    let date = prep.time.date();
    let label_y = -(prep.lattice.radius_dbu + (hy - prep.lattice.radius_dbu) / 2);
    let dot = um_to_dbu(4.0, dbu_nm).max(1);
    let label_text = |face: &str| {
        format!("{} V{} {} {}", origin.name, origin.version, date, face).to_uppercase()
    };

    // Metasurface face.
    let mut extras = Vec::new();
    extras.extend(on(&l_marks, prep.marks.crosses()));
    extras.extend(on(&l_marks, vec![prep.marks.flag()]));
    // Verniers in the street only: inside the die they would need windows of their own.
    let street = opts.mark_design == MarkDesign::Kerf;
    if street {
        extras.extend(on(&l_marks, prep.marks.verniers(marks::Face::Metasurface)));
    }
    extras.extend(on(&l_keep, prep.marks.keepouts()));
    extras.extend(on(&l_out, vec![rect(-hx, -hy, hx, hy)]));
    extras.extend(on(
        &l_lab,
        marks::label(&label_text("METASURFACE FACE"), 0, label_y, dot, 9 * hx / 5),
    ));
    let ms_top = format!("{name}_METASURFACE");
    let job = MetasurfaceJob {
        lib_name: format!("{name}_MS"),
        top_name: ms_top.clone(),
        dbu_nm,
        time: prep.time,
        lattice: prep.lattice,
        chooser: prep.chooser(opts),
        posts: &prep.posts,
        post_layer: (l_posts.layer, l_posts.datatype),
        symmetric: prep.symmetric,
        arrays: opts.arrays,
        diagonal_arrays: opts.diagonal_arrays,
        extras,
    };
    let out = &inputs.out_dir;
    progress.set_message("metasurface");
    let mut ms_stream = GdsStream::create(out.join(METASURFACE_GDS))?;
    let stats = job.write(&mut ms_stream, progress)?;
    let ms_pending = ms_stream.finish();

    // Aperture face: planned in metasurface-face coordinates, then mirrored as the PDK says.
    progress.set_message("aperture");
    let mir = |p: Poly| {
        if prep.mirror_aperture {
            mirror_x(&p)
        } else {
            p
        }
    };
    // Windows in the film only for marks inside the die; kerf marks sit on the street's clear
    // glass, outside the film.
    let in_die = opts.mark_design == MarkDesign::Window;
    let windows: Vec<(i64, i64, i64, i64)> = prep
        .marks
        .keepouts()
        .into_iter()
        .filter(|_| in_die)
        .map(|p| {
            (
                p[0].0.min(p[2].0),
                p[0].1.min(p[2].1),
                p[0].0.max(p[2].0),
                p[0].1.max(p[2].1),
            )
        })
        .collect();
    let film = aperture::film((hx, hy), prep.aperture_radius_dbu, &windows)?;
    let mut ap_polys: Vec<LayerPoly> = Vec::new();
    ap_polys.extend(on(&l_ap, film.polygons.iter().cloned().map(mir).collect()));
    ap_polys.extend(on(
        &l_marks,
        prep.marks.frames().into_iter().map(mir).collect(),
    ));
    ap_polys.extend(on(&l_marks, vec![mir(prep.marks.flag())]));
    if street {
        ap_polys.extend(on(
            &l_marks,
            prep.marks
                .verniers(marks::Face::Aperture)
                .into_iter()
                .map(mir)
                .collect(),
        ));
    }
    ap_polys.extend(on(
        &l_keep,
        prep.marks.keepouts().into_iter().map(mir).collect(),
    ));
    ap_polys.extend(on(&l_out, vec![rect(-hx, -hy, hx, hy)]));
    // Labels read correctly in the file (they are read from the face they are written on).
    let ap_face = if prep.mirror_aperture {
        "APERTURE FACE MIRRORED X"
    } else {
        "APERTURE FACE"
    };
    ap_polys.extend(on(
        &l_lab,
        marks::label(&label_text(ap_face), 0, label_y, dot, 9 * hx / 5),
    ));
    let ap_top = format!("{name}_APERTURE");
    let mut buf = Vec::with_capacity(1 << 16);
    records::library_head(&mut buf, &format!("{name}_AP"), dbu_nm, prep.time)?;
    records::struct_begin(&mut buf, &ap_top, prep.time)?;
    for e in &ap_polys {
        records::boundary(&mut buf, e.layer, e.datatype, &records::pts_i32(&e.poly)?)?;
    }
    records::struct_end(&mut buf);
    records::library_end(&mut buf);
    let mut ap_stream = GdsStream::create(out.join(APERTURE_GDS))?;
    ap_stream.write(&mut buf)?;
    let ap_pending = ap_stream.finish();

    let mut lyp_stream = GdsStream::create(out.join(LYP))?;
    lyp_stream.write(&mut lyp::lyp(rules).into_bytes())?;
    let lyp_pending = lyp_stream.finish();

    // All complete; renamed into place together with layout.json below.
    let pending = [ms_pending, ap_pending, lyp_pending];
    let files: Vec<FileEntry> = pending
        .iter()
        .map(|p| FileEntry {
            path: p.written.path.display().to_string(),
            bytes: p.written.bytes,
            sha256: p.written.sha256.clone(),
        })
        .collect();
    progress.finish();

    let nm = |dbu: f64| dbu * dbu_nm as f64;
    let post_cells = prep
        .posts
        .iter()
        .enumerate()
        .map(|(k, p)| PostCellReport {
            cell: metasurface::post_cell_name(k),
            diameter_um: prep.pdk.library.posts[k].diameter_um,
            bias_nm: prep
                .pdk
                .rules
                .bias_nm(prep.pdk.library.posts[k].diameter_um * 1000.0),
            vertices: p.vertices.len(),
            equivalent_diameter_nm: nm(p.equivalent_diameter_dbu),
            diameter_error_nm: nm(p.diameter_error_dbu),
            area_rel_error: p.area_rel_error,
            posts: stats.posts_by_cell[k],
        })
        .collect();
    let ap_marks: Vec<(i64, i64)> = prep
        .marks
        .centres_dbu
        .iter()
        .map(|&(x, y)| {
            if prep.mirror_aperture {
                (-x, y)
            } else {
                (x, y)
            }
        })
        .collect();
    let report = LayoutReport {
        name: origin.name.to_string(),
        version: origin.version.to_string(),
        pdk: prep.pdk.record(),
        timestamp: prep.time.iso(),
        dbu_nm,
        die_dbu: [2 * hx, 2 * hy],
        hierarchy: stats.hierarchy.to_string(),
        posts: stats.posts,
        posts_by_cell: stats.posts_by_cell.clone(),
        srefs: stats.srefs,
        arefs: stats.arefs,
        post_cells,
        diameter_error_bound_nm: nm(PostPolygon::DIAMETER_ERROR_BOUND_DBU),
        lookup: LookupReport {
            rule: format!("{:?}", opts.lookup).to_lowercase(),
            definition: match opts.lookup {
                LookupRule::Complex => "argmin_k sum_{TE,TM} |t_k - A exp(i phi)|^2, lowest index on ties".into(),
                LookupRule::Phase => "argmax_k cos(phi - arg(t_TE + t_TM)), lowest index on ties".into(),
            },
            target_amplitude: prep.plan.amplitude,
            table_bins: opts.lookup_bins,
            ambiguous_bins: prep.plan.ambiguous_bins,
            angle_source: match (prep.plan.radius_step_um, prep.plan.angle_step_deg) {
                (Some(s), _) => format!("per radius (tables every {s} um): the post layer at design.json local_incidence mean_deg, the cover film and exit at the direction the design sends the light there, s_out = n sin(theta_in) + (lambda / 2 pi) dphi/dr (pdk::exit)"),
                (None, Some(s)) => format!("design.json local_incidence mean_deg, tables every {s} deg"),
                (None, None) if opts.use_local_angle => "normal incidence (design.json has no local_incidence)".into(),
                (None, None) => "normal incidence".into(),
            },
            wavelength_um: prep.wavelength_um,
        },
        lattice: LatticeReport {
            pitch_dbu: prep.lattice.pitch_dbu,
            radius_dbu: prep.lattice.radius_dbu,
            inclusion_rule: "site centre inside the metasurface radius: (i p)^2 + (j p)^2 <= R^2 (integer dbu)".into(),
            phase_centre_um: opts.phase_centre_um,
        },
        marks: MarksReport {
            design: match opts.mark_design {
                MarkDesign::Kerf => "box-in-box: cross (metasurface face) inside a square frame (aperture face); triangular flag beside mark 0; in the dicing street, outside the die outline (the die is diced at its outline and the marks go with the street)",
                MarkDesign::Window => "box-in-box: cross (metasurface face) inside a square frame (aperture face); triangular flag beside mark 0; inside the die, each in a clear window of the aperture film (the keep-out square)",
            }
            .into(),
            metasurface_face_dbu: prep.marks.centres_dbu.clone(),
            aperture_face_dbu: ap_marks,
            flag_mark_index: 0,
            half_frame_dbu: prep.marks.half_frame_dbu,
            half_cross_dbu: prep.marks.half_cross_dbu,
            half_keepout_dbu: prep.marks.half_keepout_dbu,
        },
        aperture: ApertureReport {
            representation: if film.polygons.len() > 4 {
                format!("four quadrant polygons of the film around a square of half side 1.25 r, plus sectors between that square and the disc (GDSII's 8191-point limit); {}", film_holes(in_die))
            } else {
                format!("four quadrant polygons of the film meeting along the axes; {}", film_holes(in_die))
            },
            mirror: if prep.mirror_aperture { "x -> -x".into() } else { "none".into() },
            diameter_um: system.aperture.diameter_um,
            film,
        },
        top_cells: [ms_top, ap_top],
        layers: rules
            .layers
            .iter()
            .map(|(k, l)| (k.clone(), (l.layer, l.datatype)))
            .collect(),
        files,
        seconds: start.elapsed().as_secs_f64(),
        stats: Some(stats),
    };
    // The masks, the .lyp and layout.json are committed together, the report last: a run
    // killed before this point leaves the previous set whole, and one killed during the four
    // renames is caught by `metafab run`'s output hashes.
    let mut report_file = crate::io::AtomicFile::create(out.join(REPORT_JSON))?;
    report_file.write_all(&crate::io::json_bytes(out.join(REPORT_JSON), &report)?)?;
    for p in pending {
        p.commit()?;
    }
    report_file.commit()?;
    Ok(report)
}
