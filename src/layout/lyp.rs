//! The KLayout layer-properties file (`masks.lyp`) written beside the masks: one entry per
//! layer of the PDK's layer map, with its name, a colour per role, and hollow fill for the
//! non-exposed layers (outline, keep-out), so both masks open legibly.

use crate::pdk::Rules;

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn colour(role: &str) -> &'static str {
    match role {
        "posts" => "#ff8000",
        "aperture" => "#505050",
        "marks" => "#0080ff",
        "keepout" => "#a0a0a0",
        "outline" => "#00b000",
        "labels" => "#ff00ff",
        _ => "#808080",
    }
}

/// The `.lyp` XML for the rules' layer map (roles in name order, so the bytes are stable).
pub fn lyp(rules: &Rules) -> String {
    let mut s = String::from("<?xml version=\"1.0\" encoding=\"utf-8\"?>\n<layer-properties>\n");
    for (role, l) in &rules.layers {
        let c = colour(role);
        // I0 solid, I1 hollow, I9 sparse hatching.
        let dither = match (role.as_str(), l.exposed) {
            (_, false) => "I1",
            ("aperture", _) => "I9",
            _ => "I0",
        };
        s.push_str(&format!(
            " <properties>\n  <frame-color>{c}</frame-color>\n  <fill-color>{c}</fill-color>\n  <frame-brightness>0</frame-brightness>\n  <fill-brightness>0</fill-brightness>\n  <dither-pattern>{dither}</dither-pattern>\n  <valid>true</valid>\n  <visible>true</visible>\n  <transparent>false</transparent>\n  <width>1</width>\n  <marked>false</marked>\n  <animation>0</animation>\n  <name>{} {}/{} ({role})</name>\n  <source>{}/{}@*</source>\n </properties>\n",
            xml_escape(&l.name),
            l.layer,
            l.datatype,
            l.layer,
            l.datatype
        ));
    }
    s.push_str("</layer-properties>\n");
    s
}
