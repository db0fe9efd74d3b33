//! Input checking for the layout stage: load the PDK, `design.json` and the recipe's layout
//! options, convert every length to database units once, build the post polygons, the lattice,
//! the mark plan and the lookup plan, and reject bad input with one-line errors before any file
//! is opened.

use super::lattice::SiteChooser;
use super::lookup::LookupPlan;
use super::marks::MarkPlan;
use super::{um_to_dbu, LayoutInputs, LayoutOptions, MarkDesign};
use crate::design::file::DesignOwner;
use crate::design::DesignFile;
use crate::error::{Error, Result};
use crate::gds::write::elements as records;
use crate::gds::GdsTime;
use crate::mask::post_polygon::PostPolygon;
use crate::mask::Lattice;
use crate::pdk::{LayerSpec, Pdk};
use crate::system::{Origin, System};
/// Everything checked and derived before any file is opened.
pub struct Prepared {
    pub pdk: Pdk,
    pub design: DesignFile,
    pub wavelength_um: f64,
    pub time: GdsTime,
    pub lattice: Lattice,
    pub posts: Vec<PostPolygon>,
    pub plan: LookupPlan,
    pub marks: MarkPlan,
    pub half_die_dbu: (i64, i64),
    pub aperture_radius_dbu: i64,
    pub mirror_aperture: bool,
    pub symmetric: bool,
}

pub(super) fn layer(pdk: &Pdk, role: &str) -> Result<LayerSpec> {
    pdk.rules.layer(role).cloned().map_err(|_| {
        Error::input(
            pdk.dir.join("rules.toml"),
            format!("layers.{role}"),
            "missing (layout needs posts, aperture, marks, keepout, outline, labels)",
        )
    })
}

/// Check every input against the resolved PDK ([`crate::pdk::resolve`]); nothing is written.
pub fn prepare(
    system: &System,
    opts: &LayoutOptions,
    origin: &Origin,
    pdk: &Pdk,
    inputs: &LayoutInputs,
) -> Result<Prepared> {
    let time = GdsTime::parse(inputs.timestamp.as_deref().unwrap_or(&opts.timestamp))?;
    let pdk = pdk.clone();
    let rules_path = pdk.dir.join("rules.toml");
    let design_path = inputs
        .design
        .clone()
        .unwrap_or_else(|| inputs.out_dir.join("design.json"));
    if !design_path.is_file() {
        return Err(Error::input(
            &design_path,
            "design.json",
            "not found (run `metafab design` first or pass --design PATH)",
        ));
    }
    let (design, wavelength_um) = DesignFile::load_checked(
        &design_path,
        system.metasurface.diameter_um / 2.0,
        Some(system.optics.wavelength_um),
    )?;
    design.check_owner(&design_path, &DesignOwner::of(origin.name, system))?;
    if (pdk.library.design_wavelength_um - wavelength_um).abs() > 1e-6 {
        return Err(Error::input(
            &design_path,
            "wavelength_um",
            format!(
                "design wavelength {wavelength_um} um does not match the library's design wavelength {} um",
                pdk.library.design_wavelength_um
            ),
        ));
    }
    for role in ["posts", "aperture", "marks", "keepout", "outline", "labels"] {
        layer(&pdk, role)?;
    }
    let mirror_aperture = match pdk.rules.mask.get("aperture_face_mirror").map(|s| s.trim()) {
        Some("x") => true,
        Some("none") | None => false,
        Some(other) => {
            return Err(Error::input(
                &rules_path,
                "mask.aperture_face_mirror",
                format!("`{other}` is not supported (allowed: x, none)"),
            ))
        }
    };
    let dbu_nm = pdk.rules.dbu_nm;
    let um = |v: f64| um_to_dbu(v, dbu_nm);
    let pitch_um = pdk.library.cell.pitch_um;
    let pitch_dbu = um(pitch_um);
    if ((pitch_um * 1000.0 / dbu_nm as f64) - pitch_dbu as f64).abs() > 1e-6 || pitch_dbu < 2 {
        return Err(Error::input(
            &rules_path,
            "dbu_nm",
            format!("the library pitch {pitch_um} um is not a whole number of {dbu_nm} nm database units"),
        ));
    }
    let mut posts = Vec::with_capacity(pdk.library.posts.len());
    // Drawn = target + the rules' mask bias (the process brings it back to the target).
    let drawn_nm = pdk.drawn_diameters_nm();
    for (k, post) in pdk.library.posts.iter().enumerate() {
        let d_dbu = drawn_nm[k] / dbu_nm as f64;
        let poly = PostPolygon::new(d_dbu, pdk.rules.post_vertices)?;
        if 2 * poly.half_extent_dbu >= pitch_dbu {
            return Err(Error::input(
                &pdk.library_file,
                format!("posts[{k}].diameter_um"),
                format!(
                    "post {k} ({} um) drawn as a {}-gon is {} dbu wide, not narrower than the pitch {pitch_dbu} dbu",
                    post.diameter_um,
                    pdk.rules.post_vertices,
                    2 * poly.half_extent_dbu
                ),
            ));
        }
        posts.push(poly);
    }
    let sys = system;
    let radius_dbu = um(sys.metasurface.diameter_um / 2.0);
    let half_die_dbu = (um(opts.die_um[0] / 2.0), um(opts.die_um[1] / 2.0));
    let rp = origin.file;
    if radius_dbu > half_die_dbu.0.min(half_die_dbu.1) {
        return Err(Error::input(
            rp,
            "layout.die_um",
            format!(
                "the metasurface (diameter {} um) is larger than the die {:?} um",
                sys.metasurface.diameter_um, opts.die_um
            ),
        ));
    }
    records::to_i32(half_die_dbu.0.max(half_die_dbu.1))?;
    let marks = MarkPlan::new(
        &pdk.rules.marks,
        (um(opts.mark_offset_um[0]), um(opts.mark_offset_um[1])),
        um,
    );
    let k = marks.half_keepout_dbu;
    let (ox, oy) = marks.centres_dbu[0];
    if ox - k <= 0 || oy - k <= 0 {
        return Err(Error::input(
            rp,
            "layout.mark_offset_um",
            format!(
                "the mark keep-outs (half side {} um) cross the axes",
                k as f64 * dbu_nm as f64 / 1000.0
            ),
        ));
    }
    match opts.mark_design {
        MarkDesign::Window => {
            if ox + k >= half_die_dbu.0 || oy + k >= half_die_dbu.1 {
                return Err(Error::input(
                    rp,
                    "layout.mark_offset_um",
                    format!(
                        "the mark keep-outs reach beyond the die {:?} um (mark_design = \"window\" puts the marks inside the die)",
                        opts.die_um
                    ),
                ));
            }
            let near = ((ox - k) as f64).hypot((oy - k) as f64);
            if near < radius_dbu as f64 {
                return Err(Error::input(
                    rp,
                    "layout.mark_offset_um",
                    format!(
                        "the mark keep-outs overlap the metasurface (radius {} um)",
                        sys.metasurface.diameter_um / 2.0
                    ),
                ));
            }
        }
        MarkDesign::Kerf => {
            if ox - k < half_die_dbu.0 && oy - k < half_die_dbu.1 {
                return Err(Error::input(
                    rp,
                    "layout.mark_offset_um",
                    format!(
                        "mark_design = \"kerf\" needs the mark keep-outs (half side {} um) wholly outside the die {:?} um, in the dicing street (or use mark_design = \"window\")",
                        k as f64 * dbu_nm as f64 / 1000.0,
                        opts.die_um
                    ),
                ));
            }
            records::to_i32(ox + k)?;
            records::to_i32(oy + k)?;
        }
    }
    if marks.frame_width_dbu + marks.flag_dbu > k - marks.half_frame_dbu {
        return Err(Error::input(
            &rules_path,
            "marks.flag_um",
            "the flag must fit between the frame and the keep-out edge (flag_um + frame_width_um <= keepout_um)",
        ));
    }
    opts.check_size(sys, pdk.library.cell.pitch_um, rp)?;
    let plan = LookupPlan::new(&pdk.library, wavelength_um, &design, opts)?;
    Ok(Prepared {
        aperture_radius_dbu: um(sys.aperture.diameter_um / 2.0),
        symmetric: opts.symmetric(),
        pdk,
        design,
        wavelength_um,
        time,
        lattice: Lattice {
            pitch_dbu,
            radius_dbu,
        },
        posts,
        plan,
        marks,
        half_die_dbu,
        mirror_aperture,
    })
}

impl Prepared {
    /// The site chooser for this preparation.
    pub fn chooser<'a>(&'a self, opts: &LayoutOptions) -> SiteChooser<'a> {
        SiteChooser {
            plan: &self.plan,
            phase: &self.design.phase,
            design: &self.design,
            pitch_um: self.pdk.library.cell.pitch_um,
            centre_um: opts.phase_centre_um,
            lattice: self.lattice,
            posts: self.pdk.library.posts.len(),
        }
    }
}
