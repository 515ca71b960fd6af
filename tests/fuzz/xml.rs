//! The XML mutator of tests/fuzz.rs: hostile attribute values and lines for Mitsuba scenes.

use super::{Mutation, boundary};

/// Values a mutation writes into an XML attribute.
const XML_VALUES: &[&str] = &[
    "",
    "0",
    "-1",
    "nan",
    "inf",
    "1e39",
    "1e-45",
    "4294967296",
    "1, 2",
    "1 2 3 4",
    "$undefined",
    "$",
    "$radius$radius",
    "&amp;",
    "true",
    "x",
    "/dev/zero",
    "marble-sphere.xml",
    "../../../../etc/passwd",
    "-90",
    "0, 0, 0",
];

/// Elements a mutation inserts.
const XML_LINES: &[&str] = &[
    "<include filename=\"marble-sphere.xml\"/>",
    "<include filename=\"/dev/zero\"/>",
    "<shape type=\"obj\"><string name=\"filename\" value=\"/dev/zero\"/></shape>",
    "<shape type=\"ply\"><string name=\"filename\" value=\"../meshes/bunny.ply\"/></shape>",
    "<shape type=\"cube\"><transform name=\"to_world\"><scale value=\"0\"/></transform></shape>",
    "<shape type=\"rectangle\"><transform name=\"to_world\"><matrix value=\"1 0 0 0 0 1 0 0 0 0 1 0 0 0 1 1\"/></transform></shape>",
    "<default name=\"spp\" value=\"$spp\"/>",
    "<emitter type=\"envmap\"><string name=\"filename\" value=\"missing.exr\"/></emitter>",
    "<bsdf type=\"twosided\" id=\"floor\"/>",
    "<medium type=\"homogeneous\" id=\"m2\"><rgb name=\"albedo\" value=\"2\"/></medium>",
    "<!DOCTYPE scene [<!ENTITY a \"aaaaaaaaaa\"><!ENTITY b \"&a;&a;&a;&a;&a;&a;&a;&a;&a;&a;\">]>",
    "<a><b><c><d><e><f><g/></f></e></d></c></b></a>",
    "</scene>",
    "<sensor type=\"perspective\"/>",
];

/// Applies one mutation to XML text.
pub fn mutate_xml(text: &mut String, (op, at, what): Mutation) {
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let n = lines.len().max(1);
    match op % 7 {
        // An attribute value replaced.
        0 | 1 => {
            let with: Vec<usize> = (0..lines.len()).filter(|&i| lines[i].contains("=\"")).collect();
            if let Some(&i) = with.get(at % with.len().max(1)) {
                let l = &lines[i];
                let starts: Vec<usize> = l.match_indices("=\"").map(|(k, _)| k + 2).collect();
                let s = starts[what % starts.len()];
                if let Some(len) = l[s..].find('"') {
                    let v = XML_VALUES[(what / 7) % XML_VALUES.len()];
                    lines[i] = format!("{}{v}{}", &l[..s], &l[s + len..]);
                }
            }
        }
        // A line deleted or duplicated.
        2 => {
            if !lines.is_empty() {
                let i = at % n;
                if what % 2 == 0 {
                    lines.remove(i);
                } else {
                    let l = lines[i].clone();
                    lines.insert(i, l);
                }
            }
        }
        // An element inserted.
        3 => {
            let i = at % (lines.len() + 1);
            lines.insert(i, XML_LINES[what % XML_LINES.len()].to_string());
        }
        // A tag renamed.
        4 => {
            let tags = [
                "shape",
                "bsdf",
                "emitter",
                "float",
                "rgb",
                "point",
                "transform",
                "ref",
                "medium",
                "sensor",
            ];
            if !lines.is_empty() {
                let i = at % n;
                let (from, to) = (tags[what % tags.len()], tags[(what / 11) % tags.len()]);
                lines[i] = lines[i].replace(&format!("<{from}"), &format!("<{to}"));
            }
        }
        // Truncated.
        5 => {
            let cut = boundary(text, at % (text.len() + 1));
            text.truncate(cut);
            return;
        }
        // Random characters inserted.
        _ => {
            let i = boundary(text, at % (text.len() + 1));
            let junk: String = (0..1 + what % 8)
                .map(|k| char::from_u32(((what >> (3 * k)) % 0x3000) as u32).unwrap_or('\u{fffd}'))
                .collect();
            text.insert_str(i, &junk);
            return;
        }
    }
    *text = lines.join("\n");
    text.push('\n');
}
