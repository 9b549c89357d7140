//! What differs between BML 1.0, Greta's BML and SmartBody's: namespaces, the names they
//! add, and Greta's `<description type="gretabml">` expressivity.

use super::ast::{Composition, Dialect, Expressivity};

pub const BML1_NS: &str = "http://www.bml-initiative.org/bml/bml-1.0";
pub const GRETA_NS: &str = "http://www.mindmakers.org/projects/BML";

/// The dialect of a `<bml>` element from its namespace and whether it sits in a
/// SmartBody `<act>`.
pub fn detect(namespace: Option<&str>, in_act: bool) -> Dialect {
    match namespace {
        Some(BML1_NS) => Dialect::Bml1,
        _ if in_act => Dialect::SmartBody,
        _ => Dialect::Greta,
    }
}

/// Whether an element in `namespace` is part of a block of `dialect` whose own namespace
/// is `block_ns` (anything else is a custom extension).
pub fn is_own_namespace(dialect: Dialect, block_ns: Option<&str>, namespace: Option<&str>) -> bool {
    let namespace = namespace.filter(|n| !n.is_empty());
    match dialect {
        Dialect::Bml1 => namespace == Some(BML1_NS),
        // Greta writes `<speech xmlns="">` inside its namespace and `greta:torso` with a
        // private namespace URI ("VIBNameSpace").
        Dialect::Greta | Dialect::SmartBody => {
            namespace.is_none()
                || namespace == block_ns
                || namespace == Some(GRETA_NS)
                || namespace.is_some_and(|n| {
                    n == "VIBNameSpace" || n.to_ascii_lowercase().contains("greta")
                })
        }
    }
}

/// Parses a `composition` value; Greta's `blend` is MERGE.
pub fn composition(text: &str) -> Option<Composition> {
    if text.trim().eq_ignore_ascii_case("blend") {
        return Some(Composition::Merge);
    }
    Composition::from_bml(text)
}

/// Block attributes a dialect defines beyond `id`, `characterId`, `composition`.
pub fn known_block_attribute(dialect: Dialect, name: &str) -> bool {
    match dialect {
        Dialect::Bml1 => false,
        Dialect::Greta | Dialect::SmartBody => matches!(
            name,
            "character" | "reaction_duration" | "reaction_type" | "social_attitude" | "version"
        ),
    }
}

/// Behaviour attributes a dialect adds to every element (Greta speech voice settings,
/// SmartBody's `type`/`name` handled per element).
pub fn known_behaviour_attribute(dialect: Dialect, name: &str) -> bool {
    match dialect {
        Dialect::Bml1 => false,
        Dialect::Greta | Dialect::SmartBody => matches!(
            name,
            "language"
                | "voice"
                | "text"
                | "type"
                | "priority"
                | "importance"
                | "level"
                | "sbm:handle"
                | "participant"
        ),
    }
}

/// Elements inside a Greta speech that carry prosody for its own synthesizer; they
/// have no timing of their own here and are skipped without warning.
pub fn is_speech_annotation(name: &str) -> bool {
    matches!(name, "description" | "pitchaccent" | "boundary")
}

/// Where one expressivity value goes.
pub type ExpressivityField = fn(&mut Expressivity) -> &mut f32;

/// Namespace of gestus's own expressivity attributes on behaviours: `spc`, `tmp`, `fld`,
/// `pwr`, `rep`, `opn`, `ten`, each in [-1, 1], e.g.
/// `<gesture xmlns:gx="urn:gestus:expressivity" id="g1" lexeme="BEAT" gx:pwr="0.8"/>`.
/// BML 1.0 allows extension attributes in other namespaces, so other realizers ignore them.
pub const EXPRESSIVITY_NS: &str = "urn:gestus:expressivity";

/// Where an attribute of [`EXPRESSIVITY_NS`] goes (`spc` for Greta's `SPC.value`, …).
pub fn expressivity_attribute(name: &str) -> Option<ExpressivityField> {
    EXPRESSIVITY_FIELDS
        .iter()
        .find(|(tag, _)| {
            tag.strip_suffix(".value")
                .is_some_and(|t| t.eq_ignore_ascii_case(name))
        })
        .map(|(_, field)| *field)
}

/// The expressivity elements of a Greta description and where each goes.
pub const EXPRESSIVITY_FIELDS: [(&str, ExpressivityField); 7] = [
    ("SPC.value", |e| &mut e.spc),
    ("TMP.value", |e| &mut e.tmp),
    ("FLD.value", |e| &mut e.fld),
    ("PWR.value", |e| &mut e.pwr),
    ("REP.value", |e| &mut e.rep),
    ("OPN.value", |e| &mut e.opn),
    ("TEN.value", |e| &mut e.ten),
];
