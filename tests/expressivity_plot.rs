//! `gestus plot` writes a PNG of the wrist trajectories and reports what it drew; bad
//! input is exit status 1 with a located message.

#[path = "support/cli.rs"]
mod cli;
use cli::{gestus, gestus_ok, stderr, temp_dir};

#[test]
fn plot_writes_a_png_and_a_summary() {
    let dir = temp_dir("plot");
    let bml = dir.join("beat.xml");
    let png = dir.join("beat.png");
    std::fs::write(
        &bml,
        r#"<bml xmlns="http://www.bml-initiative.org/bml/bml-1.0" id="b"><gesture id="g" lexeme="BALL" start="0.2"/></bml>"#,
    )
    .unwrap();
    let out = gestus_ok(&[
        "plot",
        bml.to_str().unwrap(),
        "-o",
        png.to_str().unwrap(),
        "--json",
        "--fps",
        "25",
    ]);
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let peak = summary["peak_speed"].as_array().unwrap();
    assert!(peak.iter().all(|v| v.as_f64().unwrap() > 0.1), "{summary}");
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    // IHDR: width and height, big-endian, after the 8-byte signature and 8-byte chunk head.
    let w = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
    let h = u32::from_be_bytes(bytes[20..24].try_into().unwrap());
    assert_eq!((w, h), (1200, 400));

    std::fs::write(
        &bml,
        "<bml id=\"b\">\n  <gesture id=\"g\" lexeme=\"BEAT\"\n</bml>",
    )
    .unwrap();
    let bad = gestus(&["plot", bml.to_str().unwrap(), "-o", png.to_str().unwrap()]);
    assert_eq!(bad.status.code(), Some(1));
    assert!(stderr(&bad).contains("beat.xml:"), "{}", stderr(&bad));
    std::fs::remove_dir_all(&dir).ok();
}
