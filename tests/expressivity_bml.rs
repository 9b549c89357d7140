//! gestus's own BML form for expressivity (attributes in `urn:gestus:expressivity`):
//! parsed, checked, and equivalent to Greta's `<description type="gretabml">`.

use gestus::bml;
use gestus::realize::{realize, Assets};

const NS: &str =
    r#"xmlns="http://www.bml-initiative.org/bml/bml-1.0" xmlns:gx="urn:gestus:expressivity""#;

#[test]
fn attributes_set_expressivity_with_checks() {
    let text = format!(
        r#"<bml {NS} id="b1"><gesture id="g1" lexeme="BEAT" gx:spc="0.5" gx:PWR="-0.3" gx:ten="7" gx:fld="x"/></bml>"#
    );
    let doc = bml::parse(&text, "t.xml").unwrap();
    let e = doc.blocks[0].behaviours[0].expressivity;
    assert_eq!((e.spc, e.pwr, e.ten, e.fld), (0.5, -0.3, 1.0, 0.0));
    let texts: Vec<String> = doc.all_warnings().filter_map(|w| w.text.clone()).collect();
    assert!(texts.iter().any(|t| t.contains("ten=7")), "{texts:?}");
    assert!(texts.iter().any(|t| t.contains("fld")), "{texts:?}");
    // An attribute on the element wins over a description.
    let both = format!(
        r#"<bml {NS} id="b1"><gesture id="g1" lexeme="BEAT" gx:pwr="0.9"><description priority="1" type="gretabml"><PWR.value>-0.9</PWR.value><SPC.value>0.4</SPC.value></description></gesture></bml>"#
    );
    let e = bml::parse(&both, "t.xml").unwrap().blocks[0].behaviours[0].expressivity;
    assert_eq!((e.pwr, e.spc), (0.9, 0.4));
}

#[test]
fn attributes_animate_exactly_like_the_greta_description() {
    let ours = format!(
        r#"<bml {NS} id="b1"><gesture id="g1" lexeme="BIG" start="0.2" gx:spc="0.6" gx:pwr="0.7" gx:fld="-0.5" gx:opn="0.4"/></bml>"#
    );
    let greta = format!(
        r#"<bml {NS} id="b1"><gesture id="g1" lexeme="BIG" start="0.2"><description priority="1" type="gretabml"><SPC.value>0.6</SPC.value><PWR.value>0.7</PWR.value><FLD.value>-0.5</FLD.value><OPN.value>0.4</OPN.value></description></gesture></bml>"#
    );
    let neutral = format!(r#"<bml {NS} id="b1"><gesture id="g1" lexeme="BIG" start="0.2"/></bml>"#);
    let assets = Assets::builtin();
    let run = |t: &str| {
        realize(&bml::parse(t, "t.xml").unwrap(), &assets, 25.0)
            .unwrap()
            .recording
    };
    let (a, b, n) = (run(&ours), run(&greta), run(&neutral));
    assert_eq!(a, b, "the two forms give the same animation");
    assert_ne!(a, n, "and the values change it");
}
