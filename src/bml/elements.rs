//! Reads one behaviour element into a [`Behaviour`]: its id, sync-point attributes,
//! element-specific attributes and children, and Greta's expressivity description.

use super::ast::*;
use super::block::{attribute_warning, BlockCtx};
use super::dialect;
use super::embr;
use super::feedback::WarningType;
use super::time_ref::{canonical_sync_name, parse_number, TimeRef};
use super::Id;

mod speech;
use roxmltree::Node;

/// Most repetitions of a gesture or head movement.
const MAX_REPETITION: u32 = 100;
/// Fewest cycles of a head movement (a tenth of a nod still moves).
const MIN_HEAD_CYCLES: f32 = 0.1;

/// The attributes of one element, each marked once read, so that the rest can be
/// reported as unsupported.
struct Attrs<'n> {
    list: Vec<(roxmltree::Attribute<'n, 'n>, bool)>,
}

impl<'n> Attrs<'n> {
    fn take(&mut self, name: &str) -> Option<(&'n str, usize)> {
        let (a, used) = self
            .list
            .iter_mut()
            .find(|(a, _)| dialect::is_core_attribute(a.namespace()) && a.name() == name)?;
        *used = true;
        Some((a.value(), a.range().start))
    }
}

/// Reads a behaviour element. `None`: not a behaviour (warned); `Err`: a behaviour that
/// cannot be created (warned), such as a custom one: other behaviours that refer to it
/// are then told so, and inside `<required>` it fails the block.
pub(super) fn read_behaviour(
    cx: &mut BlockCtx,
    node: Node,
    required: bool,
) -> Option<Result<Behaviour, Dropped>> {
    let name = cx.tag(node);
    let at = node.range().start;
    let id = node
        .attribute("id")
        .map(str::trim)
        .filter(|s| !s.is_empty());
    if cx.is_custom(node) {
        cx.unknown_element(node, id);
        return id.map(|id| {
            Err(Dropped {
                id: id.into(),
                required,
            })
        });
    }
    let mut attrs = Attrs {
        list: node.attributes().map(|a| (a, false)).collect(),
    };
    attrs.take("id");
    // BML 1.0 requires an id; Greta's planner leaves it out of some gazes. The name is
    // made before the element is read so that its warnings name it too.
    let generated = (id.is_none() && cx.dialect != Dialect::Bml1)
        .then(|| format!("{name}{}", cx.behaviour_count() + 1));
    let mut r = Reader {
        cx,
        id: id.or(generated.as_deref()).unwrap_or(name),
        ok: true,
    };
    let Some(kind) = r.kind(name, node, &mut attrs) else {
        r.cx.unknown_element(node, None);
        return None;
    };
    let id = match (id, &generated) {
        (Some(id), _) => {
            if id.contains(':') {
                r.warn(
                    WarningType::ParsingFailure,
                    format!("id '{id}' holds ':', so no sync reference can name it"),
                    at,
                );
            }
            Id::from(id)
        }
        (None, Some(id)) => {
            r.warn(
                WarningType::ParsingFailure,
                format!("<{name}> without id, named '{id}'"),
                at,
            );
            id.into()
        }
        (None, None) => {
            r.cx.warn(
                WarningType::ParsingFailure,
                None,
                format!("<{name}> without id ignored"),
                at,
            );
            return None;
        }
    };
    let mut behaviour = Behaviour {
        id,
        kind,
        required,
        expressivity: Expressivity::default(),
        intensity: 1.0,
        reference: None,
        syncs: Vec::new(),
        pos: (r.cx.pos)(at),
    };
    r.read_syncs(&mut behaviour, &mut attrs);
    if r.cx.dialect == Dialect::Embr {
        r.read_embr_attributes(&mut behaviour, &mut attrs);
    }
    for child in node.children().filter(Node::is_element) {
        match r.cx.tag(child) {
            "description" => r.read_description(&mut behaviour, child),
            tag if reads_child(&behaviour.kind, name, tag) => {}
            _ => r.cx.unknown_element(child, Some(&behaviour.id)),
        }
    }
    r.read_expressivity_attributes(&mut behaviour, &mut attrs);
    for (a, used) in &attrs.list {
        let known =
            a.namespace().is_none() && dialect::known_behaviour_attribute(r.cx.dialect, a.name());
        if !used && !known {
            let on = format!(" on <{name}>");
            let text = attribute_warning(node, a.namespace(), a.name(), &on);
            r.cx.warn(
                WarningType::CustomAttributeNotSupported,
                Some(&behaviour.id),
                text,
                a.range().start,
            );
        }
    }
    Some(if r.ok {
        Ok(behaviour)
    } else {
        Err(Dropped {
            id: behaviour.id,
            required,
        })
    })
}

/// Whether the `element` of `kind` reads its child `tag` itself (besides the
/// `<description>` of every behaviour): a speech its text and markers and a posture its
/// stance and poses, each warning about the rest, and Greta's `<face>` its `<lexeme>`.
fn reads_child(kind: &BehaviourKind, element: &str, tag: &str) -> bool {
    match kind {
        BehaviourKind::Speech(_) | BehaviourKind::Posture(_) | BehaviourKind::PostureShift(_) => {
            true
        }
        _ => element == "face" && tag == "lexeme",
    }
}

/// Reads the parts of one behaviour, remembering whether it can be created.
struct Reader<'c, 'p> {
    cx: &'c mut BlockCtx<'p>,
    id: &'c str,
    ok: bool,
}

impl Reader<'_, '_> {
    fn warn(&mut self, ty: WarningType, text: String, at: usize) {
        self.cx.warn(ty, Some(self.id), text, at);
    }

    /// A required attribute; its absence means the behaviour cannot be created.
    fn required(&mut self, attrs: &mut Attrs, names: &[&str], node: Node) -> Id {
        if let Some((v, _)) = names.iter().find_map(|n| attrs.take(n)) {
            return v.into();
        }
        self.ok = false;
        let text = format!(
            "<{}> needs attribute '{}'",
            node.tag_name().name(),
            names[0]
        );
        self.warn(WarningType::CannotCreateBehavior, text, node.range().start);
        Id::default()
    }

    /// An enumerated attribute; an unknown value is warned about and ignored.
    fn enumerated<T>(
        &mut self,
        attrs: &mut Attrs,
        name: &str,
        parse: fn(&str) -> Option<T>,
    ) -> Option<T> {
        let (v, at) = attrs.take(name)?;
        let parsed = parse(v);
        if parsed.is_none() {
            self.warn(
                WarningType::ParsingFailure,
                format!("{name}='{v}' is not a known value; ignored"),
                at,
            );
        }
        parsed
    }

    /// A number in `[lo, hi]`, clamped with a warning; non-numbers give `default`.
    fn number(&mut self, attrs: &mut Attrs, name: &str, default: f32, lo: f32, hi: f32) -> f32 {
        match attrs.take(name) {
            Some((v, at)) => self.checked_number(v, name, default, lo, hi, at),
            None => default,
        }
    }

    fn checked_number(
        &mut self,
        v: &str,
        name: &str,
        default: f32,
        lo: f32,
        hi: f32,
        at: usize,
    ) -> f32 {
        match parse_number(v) {
            Ok(x) if (f64::from(lo)..=f64::from(hi)).contains(&x) => x as f32,
            Ok(x) => {
                let c = (x as f32).clamp(lo, hi);
                self.warn(
                    WarningType::ParsingFailure,
                    format!("{name}={v} outside [{lo}, {hi}], clamped to {c}"),
                    at,
                );
                c
            }
            Err(e) => {
                self.warn(
                    WarningType::ParsingFailure,
                    format!("{name}: {e}; {default} used"),
                    at,
                );
                default
            }
        }
    }

    /// A gesture's whole repetitions (a stroke is not cut): a fraction is rounded, warned.
    fn repetition(&mut self, attrs: &mut Attrs, names: &[&str]) -> u32 {
        let Some((v, at)) = names.iter().find_map(|n| attrs.take(n)) else {
            return 1;
        };
        let n = self.checked_number(v, "repetition", 1.0, 1.0, MAX_REPETITION as f32, at);
        if n.fract() != 0.0 {
            self.warn(
                WarningType::ParsingFailure,
                format!("repetition={v} is not a whole number, {} used", n.round()),
                at,
            );
        }
        n.round() as u32
    }

    /// A head's cycles, fractions kept (SmartBody `repeats="0.5"`): at least
    /// [`MIN_HEAD_CYCLES`], at most [`MAX_REPETITION`].
    fn cycles(&mut self, attrs: &mut Attrs) -> f32 {
        match ["repetition", "repeats"].iter().find_map(|n| attrs.take(n)) {
            Some((v, at)) => self.checked_number(
                v,
                "repetition",
                1.0,
                MIN_HEAD_CYCLES,
                MAX_REPETITION as f32,
                at,
            ),
            None => 1.0,
        }
    }

    /// A gaze needs a target or an offset from straight ahead (the form OpenBMLParser's
    /// and Greta's gaze aversions take); with neither, BML 1.0's can not be created and a
    /// dialect's looks straight ahead, warned.
    fn gaze(&mut self, attrs: &mut Attrs, node: Node) -> GazeSpec {
        let spec = GazeSpec {
            target: attrs.take("target").map(|(v, _)| v.into()),
            influence: self.enumerated(attrs, "influence", GazeInfluence::from_bml),
            offset_angle: self.number(attrs, "offsetAngle", 0.0, -360.0, 360.0),
            offset_direction: self.enumerated(attrs, "offsetDirection", OffsetDirection::from_bml),
        };
        let aimless =
            spec.target.is_none() && spec.offset_angle == 0.0 && spec.offset_direction.is_none();
        if aimless && self.cx.dialect == Dialect::Bml1 {
            self.required(attrs, &["target"], node);
        } else if aimless {
            self.warn(
                WarningType::ParsingFailure,
                format!(
                    "<{}> without target or offset: looks straight ahead",
                    node.tag_name().name()
                ),
                node.range().start,
            );
        }
        spec
    }

    fn kind(&mut self, name: &str, node: Node, attrs: &mut Attrs) -> Option<BehaviourKind> {
        // Greta and SmartBody may name the lexeme `type` (SmartBody `<head type="NOD">`) or `name`.
        let lexeme_names: &[&str] = if self.cx.dialect == Dialect::Bml1 {
            &["lexeme"]
        } else {
            &["lexeme", "type", "name"]
        };
        let dialect_only = matches!(name, "face" | "torso" | "shoulder");
        if dialect_only && self.cx.dialect == Dialect::Bml1 {
            return None;
        }
        Some(match name {
            "gesture" => BehaviourKind::Gesture(GestureSpec {
                lexeme: self.required(attrs, lexeme_names, node),
                mode: self.enumerated(attrs, "mode", HandMode::from_bml),
                repetition: self.repetition(attrs, &["repetition", "repeats"]),
                target: attrs.take("target").map(|(v, _)| v.into()),
            }),
            "pointing" => BehaviourKind::Pointing(PointingSpec {
                target: self.required(attrs, &["target"], node),
                mode: self.enumerated(attrs, "mode", HandMode::from_bml),
            }),
            "head" => BehaviourKind::Head(HeadSpec {
                lexeme: self.required(attrs, lexeme_names, node),
                amount: self.number(attrs, "amount", 0.5, -1.0, 1.0),
                repetition: self.cycles(attrs),
            }),
            "headDirectionShift" => BehaviourKind::HeadDirectionShift {
                target: attrs.take("target").map(|(v, _)| v.into()),
            },
            // SmartBody's gaze controller stays on its target until the next gaze: one
            // without a `ready`, `relax` or `end` is a gazeShift (kept as the rest gaze).
            "gaze"
                if self.cx.dialect == Dialect::SmartBody
                    && ["ready", "relax", "end"]
                        .iter()
                        .all(|s| node.attribute(*s).is_none()) =>
            {
                BehaviourKind::GazeShift(self.gaze(attrs, node))
            }
            "gaze" => BehaviourKind::Gaze(self.gaze(attrs, node)),
            "gazeShift" => BehaviourKind::GazeShift(self.gaze(attrs, node)),
            "posture" => BehaviourKind::Posture(self.posture(node)),
            "postureShift" => BehaviourKind::PostureShift(self.posture(node)),
            "locomotion" => BehaviourKind::Locomotion {
                target: self.required(attrs, &["target"], node),
                manner: attrs.take("manner").map(|(v, _)| v.to_string()),
            },
            "faceLexeme" | "faceShift" => {
                let spec = FaceSpec {
                    lexeme: self.required(attrs, &["lexeme"], node),
                    amount: self.number(attrs, "amount", 0.5, -1.0, 1.0),
                };
                if name == "faceLexeme" {
                    BehaviourKind::FaceLexeme(spec)
                } else {
                    BehaviourKind::FaceShift(spec)
                }
            }
            "faceFacs" => self.facs(attrs),
            // SmartBody: <face type="facs" au="26" amount="1"/>.
            "face"
                if self.cx.dialect == Dialect::SmartBody
                    && node
                        .attribute("type")
                        .is_some_and(|t| t.eq_ignore_ascii_case("facs")) =>
            {
                attrs.take("type");
                self.facs(attrs)
            }
            // EMBR: <face type="happy" intensity="0.8"/> (an EmotionML category).
            "face" if self.cx.dialect == Dialect::Embr => BehaviourKind::FaceLexeme(FaceSpec {
                lexeme: self.required(attrs, &["type"], node),
                amount: self.number(attrs, "intensity", 1.0, -1.0, 1.0),
            }),
            // Greta: <face amount><lexeme lexeme="joy"/></face>.
            "face" => {
                let amount = self.number(attrs, "amount", 1.0, -1.0, 1.0);
                let lexeme = node
                    .children()
                    .find(|c| self.cx.tag(*c) == "lexeme")
                    .and_then(|c| c.attribute("lexeme"))
                    .map(Id::from);
                let lexeme = match lexeme {
                    Some(l) => l,
                    None => self.required(attrs, &["lexeme"], node),
                };
                BehaviourKind::FaceLexeme(FaceSpec { lexeme, amount })
            }
            "speech" => BehaviourKind::Speech(self.speech(node)),
            "wait" => BehaviourKind::Wait,
            "torso" => BehaviourKind::Torso(TorsoSpec {
                lexeme: self.required(attrs, lexeme_names, node),
            }),
            "shoulder" => BehaviourKind::Shoulder(TorsoSpec {
                lexeme: self.required(attrs, lexeme_names, node),
            }),
            _ => return None,
        })
    }

    /// A FACS action unit's `au`, `amount` and `side`.
    fn facs(&mut self, attrs: &mut Attrs) -> BehaviourKind {
        BehaviourKind::FaceFacs {
            au: self.number(attrs, "au", 0.0, 0.0, 100.0) as u32,
            amount: self.number(attrs, "amount", 0.5, -1.0, 1.0),
            side: self
                .enumerated(attrs, "side", FaceSide::from_bml)
                .unwrap_or(FaceSide::Both),
        }
    }

    fn posture(&mut self, node: Node) -> PostureSpec {
        let mut spec = PostureSpec {
            stance: None,
            poses: Vec::new(),
        };
        for c in node.children().filter(Node::is_element) {
            match self.cx.tag(c) {
                "stance" => {
                    spec.stance = c.attribute("type").and_then(Stance::from_bml);
                    if spec.stance.is_none() {
                        self.warn(
                            WarningType::ParsingFailure,
                            "<stance> needs a type SITTING|CROUCHING|STANDING|LYING".into(),
                            c.range().start,
                        );
                    }
                }
                "pose" => match (c.attribute("part"), c.attribute("lexeme")) {
                    (Some(p), Some(l)) => spec.poses.push((p.to_string(), l.to_string())),
                    _ => self.warn(
                        WarningType::ParsingFailure,
                        "<pose> needs part and lexeme".into(),
                        c.range().start,
                    ),
                },
                "description" => {}
                _ => self.cx.unknown_element(c, Some(self.id)),
            }
        }
        spec
    }

    /// Sync-point attributes (BML names, or SmartBody's `stroke_start`).
    fn read_syncs(&mut self, b: &mut Behaviour, attrs: &mut Attrs) {
        let names = b.kind.sync_names();
        for (a, used) in attrs.list.iter_mut() {
            let sync = canonical_sync_name(a.name());
            if *used || !dialect::is_core_attribute(a.namespace()) || !names.contains(&sync) {
                continue;
            }
            *used = true;
            if self.cx.dialect == Dialect::Embr {
                if let Some((before, inner)) = dialect::inequality(a.value()) {
                    embr::inequality(self.cx, b, sync, before, inner, a.range().start);
                    continue;
                }
            }
            match TimeRef::parse(a.value()).map(|t| t.within(&self.cx.id)) {
                Ok(time) => b.syncs.push(SyncSpec {
                    sync: sync.into(),
                    time,
                    pos: (self.cx.pos)(a.range().start),
                }),
                Err(e) => {
                    self.ok = false;
                    self.cx.warn(
                        WarningType::ParsingFailure,
                        Some(self.id),
                        format!("{sync}: {e}; behaviour ignored"),
                        a.range().start,
                    );
                }
            }
        }
    }

    /// gestus's own form: expressivity as attributes in the [`dialect::EXPRESSIVITY_NS`]
    /// namespace (`gx:spc="0.5" gx:pwr="-0.3"`), each checked and clamped to [-1, 1].
    /// Read after the Greta description so an attribute on the element wins.
    fn read_expressivity_attributes(&mut self, b: &mut Behaviour, attrs: &mut Attrs) {
        for (a, used) in attrs.list.iter_mut() {
            if a.namespace() != Some(dialect::EXPRESSIVITY_NS) {
                continue;
            }
            let Some(field) = dialect::expressivity_attribute(a.name()) else {
                continue;
            };
            *used = true;
            *field(&mut b.expressivity) =
                self.checked_number(a.value(), a.name(), 0.0, -1.0, 1.0, a.range().start);
        }
    }

    /// EMBR's `agent` on a behaviour (the block's character plays it; another one is
    /// warned) and `wait` on a speech (seconds before it starts, when nothing else
    /// times its start).
    fn read_embr_attributes(&mut self, b: &mut Behaviour, attrs: &mut Attrs) {
        if let Some((agent, at)) = attrs.take("agent") {
            embr::check_agent(self.cx, &b.id, agent, at);
        }
        if !matches!(b.kind, BehaviourKind::Speech(_)) {
            return;
        }
        if let Some((wait, at)) = attrs.take("wait") {
            let seconds = self.checked_number(wait, "wait", 0.0, 0.0, 3600.0, at);
            if !b.syncs.iter().any(|s| s.sync == "start") {
                b.syncs.push(SyncSpec {
                    sync: "start".into(),
                    time: TimeRef::Absolute(f64::from(seconds)),
                    pos: (self.cx.pos)(at),
                });
            }
        }
    }

    /// Greta `<description type="gretabml">`: expressivity, intensity, lexicon reference.
    /// Other description types are ignored, as BML 1.0 allows.
    fn read_description(&mut self, b: &mut Behaviour, node: Node) {
        if !node
            .attribute("type")
            .is_some_and(|t| t.eq_ignore_ascii_case("gretabml"))
        {
            return;
        }
        for c in node.children().filter(Node::is_element) {
            let name = self.cx.tag(c);
            let text = c.text().unwrap_or("").trim();
            let at = c.range().start;
            if name == "reference" {
                b.reference = Some(text.into());
            } else if name == "intensity" {
                b.intensity = self.checked_number(text, name, 1.0, 0.0, 10.0, at);
            } else if let Some((_, field)) = dialect::EXPRESSIVITY_FIELDS
                .iter()
                .find(|(n, _)| *n == name)
            {
                *field(&mut b.expressivity) = self.checked_number(text, name, 0.0, -1.0, 1.0, at);
            } else {
                self.cx.unknown_element(c, Some(self.id));
            }
        }
    }
}
