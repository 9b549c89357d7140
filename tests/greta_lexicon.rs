//! Greta's gestuary imported into a gestus lexicon plays Greta's own BML: the 18 Greta
//! files realize with `gestuary_camille.xml`, and the only lexemes reported missing are
//! those that no Greta lexicon file holds.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use gestus::bml;
use gestus::body::Skeleton;
use gestus::lexicon::greta::{import, GretaSources};
use gestus::realize::{realize, Assets};

#[path = "support/shared_data.rs"]
mod shared_data;
use shared_data::shared;

/// Every id and lexeme attribute of the Greta lexicon files, upper case.
fn greta_names(dir: &Path) -> BTreeSet<String> {
    let mut names = BTreeSet::new();
    for f in [
        "gestuary_camille.xml",
        "RestPose.xml",
        "HeadGestures.xml",
        "TorsoGestures.xml",
    ] {
        let text = std::fs::read_to_string(dir.join(f)).unwrap();
        let doc = roxmltree::Document::parse(&text).unwrap();
        for n in doc.descendants().filter(|n| n.is_element()) {
            for a in ["id", "lexeme"] {
                if let Some(v) = n.attribute(a) {
                    names.insert(v.to_ascii_uppercase());
                }
            }
        }
    }
    names
}

#[test]
fn greta_files_play_with_the_camille_gestuary() {
    let (Some(gestuary), Some(bml_dir)) =
        (shared("greta/gestuary_camille.xml"), shared("bml/greta"))
    else {
        return;
    };
    let skel = Skeleton::default_body();
    let imported = import(&GretaSources::from_dir_of(&gestuary).unwrap(), &skel).unwrap();
    let gestures = imported.lexicon.gestures().count();
    println!(
        "imported {gestures} gestures, {} heads, {} torso movements, {} notes",
        imported.lexicon.heads().count(),
        imported.torso.torso.len(),
        imported.notes.len()
    );
    for n in imported.notes.iter().take(12) {
        println!("  {n}");
    }
    assert!(gestures >= 280, "{gestures}");
    // Every note names where it comes from.
    assert!(imported
        .notes
        .iter()
        .all(|n| n.line >= 1 && !n.origin.is_empty()));

    let mut assets = Assets::builtin();
    assets.lexicon = imported.lexicon;
    assets.torso.extend(imported.torso);
    let known = greta_names(gestuary.parent().unwrap());
    let mut files: Vec<PathBuf> = std::fs::read_dir(&bml_dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    assert_eq!(files.len(), 18);
    let mut missing_all = BTreeSet::new();
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        let doc = bml::parse(&text, &f.display().to_string()).unwrap();
        let r = realize(&doc, &assets, 10.0).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        assert!(r.recording.frames() > 1);
        let missing: BTreeSet<String> = r
            .plan_warnings
            .iter()
            .map(|w| w.text.split('`').nth(1).unwrap_or(&w.text).to_string())
            .collect();
        println!(
            "{}: {} frames, missing {:?}",
            f.file_name().unwrap().to_string_lossy(),
            r.recording.frames(),
            missing
        );
        let held = |name: &str| {
            known.contains(
                &name
                    .rsplit_once('=')
                    .map_or(name, |(_, l)| l)
                    .to_ascii_uppercase(),
            )
        };
        for m in &missing {
            assert!(
                !held(m),
                "{}: `{m}` is in Greta's files but was reported missing",
                f.display()
            );
        }
        // Conversely, every scheduled animated lexeme that no Greta file holds (by lexeme or
        // by its description's reference) is reported.
        for b in &r.schedule.behaviours {
            let animated = matches!(
                b.kind,
                bml::BehaviourKind::Gesture(_)
                    | bml::BehaviourKind::Head(_)
                    | bml::BehaviourKind::Torso(_)
            );
            let Some(lexeme) = b.kind.lexeme().filter(|_| animated) else {
                continue;
            };
            let found = held(lexeme) || b.reference.as_deref().is_some_and(&held);
            assert_eq!(
                !found,
                missing.contains(lexeme),
                "{}: `{lexeme}`",
                f.display()
            );
        }
        missing_all.extend(missing);
    }
    println!("lexemes no Greta lexicon file holds: {missing_all:?}");
}

#[test]
fn malformed_greta_xml_is_located() {
    let skel = Skeleton::default_body();
    let src = |text: &str| GretaSources {
        gestuary: gestus::lexicon::greta::Source {
            origin: "g.xml".into(),
            text: text.into(),
        },
        hand_shapes: None,
        rest_poses: None,
        head_gestures: None,
        head_intervals: None,
        torso_gestures: None,
        torso_intervals: None,
    };
    let e = import(&src("<gestuary>\n  <gesture id=\"a\">\n</gestuary>"), &skel).unwrap_err();
    assert_eq!((e.origin.as_str(), e.line), ("g.xml", 3), "{e}");
    let bad_number = "<gestuary>\n<gesture id=\"a\"><phase><hand side=\"RIGHT\"><uniformPosition>\n<horizontalLocation value=\"NaN\"/></uniformPosition></hand></phase></gesture></gestuary>";
    let e = import(&src(bad_number), &skel).unwrap_err();
    assert_eq!(e.line, 3, "{e}");
    // Unmappable parts are reported, not dropped silently: a touch point gestus does not
    // know leaves the gesture without a hand.
    let touch = "<gestuary><gesture id=\"t\"><phase><hand side=\"RIGHT\"><touchPosition>elbow pit</touchPosition></hand></phase></gesture></gestuary>";
    let ok = import(&src(touch), &skel).unwrap();
    assert!(
        ok.notes.iter().any(|n| n.text.contains("elbow pit")),
        "{:?}",
        ok.notes
    );
    assert!(ok
        .notes
        .iter()
        .any(|n| n.item == "t" && n.text.contains("not imported")));
    let chin = touch.replace("elbow pit", "chin");
    assert!(import(&src(&chin), &skel)
        .unwrap()
        .lexicon
        .gesture("t")
        .is_some());
}
