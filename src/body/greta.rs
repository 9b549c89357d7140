//! Importer for Greta's skeleton XML (`<bones>` with local offsets in centimetres,
//! `<bonehierarchy>`, and `<chain>` joint masses and DOF limits in radians).
//!
//! Greta's file carries no BAP ids; joints whose H-ANIM name the default body knows take
//! its BAP ids (and its limits where the file gives none).

use std::collections::HashMap;

use glam::Vec3;

use super::{JointLimits, JointRecord, Skeleton};
use crate::diag::InputError;

/// Greta stores centimetres.
const CM: f32 = 0.01;

/// Parses Greta's skeleton XML; `origin` names it in errors.
pub fn from_greta_xml(text: &str, origin: &str) -> Result<Skeleton, InputError> {
    let doc = roxmltree::Document::parse(text).map_err(|e| {
        let p = e.pos();
        InputError::at(origin, p.row, p.col, e.to_string())
    })?;
    let err = |node: roxmltree::Node, msg: String| {
        let p = doc.text_pos_at(node.range().start);
        InputError::at(origin, p.row, p.col, msg)
    };
    let reference = Skeleton::default_body();

    let mut records = Vec::new();
    let mut by_name = HashMap::new();
    for bone in doc.descendants().filter(|n| n.has_tag_name("bone")) {
        let name = bone
            .attribute("name")
            .ok_or_else(|| err(bone, "<bone> without name".into()))?;
        let child = |tag: &str| bone.children().find(|c| c.has_tag_name(tag));
        let pos = child("position")
            .ok_or_else(|| err(bone, format!("bone `{name}` has no <position>")))?;
        let offset = read_xyz(pos).map_err(|m| err(pos, format!("bone `{name}`: {m}")))?;
        if let Some(rot) = child("rotation") {
            let angle = number(rot, "angle").map_err(|m| err(rot, m))?;
            if angle != 0.0 {
                return Err(err(
                    rot,
                    format!("bone `{name}`: rest rotations are not supported"),
                ));
            }
        }
        let known = reference.joint(name);
        by_name.insert(name.to_owned(), records.len());
        records.push(JointRecord {
            name: name.to_owned(),
            parent: None,
            offset: offset * CM,
            limits: known.map_or(JointLimits::FREE, |j| reference.limits()[j]),
            bap: known.map_or([0; 3], |j| reference.bap()[j]),
            mass: 1.0,
        });
    }
    for link in doc.descendants().filter(|n| n.has_tag_name("boneparent")) {
        let (Some(bone), Some(parent)) = (link.attribute("bone"), link.attribute("parent")) else {
            return Err(err(link, "<boneparent> needs bone and parent".into()));
        };
        let &i = by_name
            .get(bone)
            .ok_or_else(|| err(link, format!("<boneparent> names unknown bone `{bone}`")))?;
        records[i].parent = Some(parent.to_owned());
    }
    for joint in doc
        .descendants()
        .filter(|n| n.has_tag_name("joint") && n.ancestors().any(|a| a.has_tag_name("chain")))
    {
        let Some(&i) = joint.attribute("name").and_then(|n| by_name.get(n)) else {
            return Err(err(joint, "chain <joint> names no known bone".into()));
        };
        if joint.attribute("mass").is_some() {
            records[i].mass = number(joint, "mass").map_err(|m| err(joint, m))?;
        }
        if let Some(dof) = joint.children().find(|c| c.has_tag_name("dof")) {
            records[i].limits = read_dof(dof, records[i].limits).map_err(|m| err(dof, m))?;
        }
    }
    Skeleton::from_joints("greta", records)
        .map_err(|e| InputError::near(origin, text, &format!("\"{}\"", e.joint), e.message))
}

fn number(node: roxmltree::Node, attr: &str) -> Result<f32, String> {
    let raw = node
        .attribute(attr)
        .ok_or_else(|| format!("missing attribute `{attr}`"))?;
    let v: f32 = raw
        .trim()
        .parse()
        .map_err(|_| format!("`{attr}=\"{raw}\"` is not a number"))?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(format!("`{attr}=\"{raw}\"` must be finite"))
    }
}

fn read_xyz(node: roxmltree::Node) -> Result<Vec3, String> {
    Ok(Vec3::new(
        number(node, "x")?,
        number(node, "y")?,
        number(node, "z")?,
    ))
}

/// `<dof><x min max/>…</dof>`: axes not listed keep the fallback range.
fn read_dof(dof: roxmltree::Node, fallback: JointLimits) -> Result<JointLimits, String> {
    let mut lim = fallback;
    for axis in dof.children().filter(|c| c.is_element()) {
        let k = match axis.tag_name().name() {
            "x" => 0,
            "y" => 1,
            "z" => 2,
            other => return Err(format!("unknown DOF axis <{other}>")),
        };
        let (lo, hi) = (number(axis, "min")?, number(axis, "max")?);
        if lo > hi {
            return Err(format!("DOF {}: min > max", axis.tag_name().name()));
        }
        lim.min[k] = lo;
        lim.max[k] = hi;
    }
    Ok(lim)
}

#[cfg(test)]
mod tests {
    use super::*;

    const MINI: &str = r#"<skeleton><bones>
  <bone id="0" name="HumanoidRoot"><position x="0" y="0" z="0"/><rotation angle="0"><axis x="1" y="0" z="0"/></rotation></bone>
  <bone id="1" name="l_shoulder"><position x="10" y="20" z="0"/></bone>
  <bone id="2" name="l_elbow"><position x="0" y="-30" z="0"/></bone>
</bones><bonehierarchy>
  <boneparent bone="l_elbow" parent="l_shoulder"/>
  <boneparent bone="l_shoulder" parent="HumanoidRoot"/>
</bonehierarchy>
<chain name="arm"><joint name="l_shoulder" mass="100"><dof><x min="-3" max="1"/></dof></joint></chain>
</skeleton>"#;

    #[test]
    fn imports_offsets_in_metres_masses_and_limits() {
        let s = from_greta_xml(MINI, "mini.xml").unwrap();
        assert_eq!(s.names(), ["HumanoidRoot", "l_shoulder", "l_elbow"]);
        assert!(s.offsets()[2].distance(Vec3::new(0.0, -0.3, 0.0)) < 1e-6);
        assert_eq!(s.mass()[1], 100.0);
        assert_eq!((s.limits()[1].min.x, s.limits()[1].max.x), (-3.0, 1.0));
        // BAP ids come from the default body's H-ANIM names.
        assert_eq!(s.bap()[1], [32, 36, 34]);
    }

    #[test]
    fn bad_files_report_line_and_column() {
        let e = from_greta_xml(&MINI.replace("y=\"-30\"", "y=\"abc\""), "m.xml").unwrap_err();
        assert_eq!(e.line, 4, "{e}");
        let e = from_greta_xml(&MINI.replace("</bones>", ""), "m.xml").unwrap_err();
        assert!(e.line > 1, "{e}");
        let e = from_greta_xml(
            &MINI.replace("parent=\"l_shoulder\"", "parent=\"nope\""),
            "m.xml",
        )
        .unwrap_err();
        assert!(e.message.contains("unknown parent"), "{e}");
        assert!(from_greta_xml(&MINI.replace("y=\"20\"", "y=\"inf\""), "m.xml").is_err());
    }
}
