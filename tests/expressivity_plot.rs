//! `gestus plot` writes a PNG of the wrist trajectories and reports what it drew; bad
//! input is exit status 1 with a located message.

use std::process::Command;

fn gestus() -> Command {
    Command::new(env!("CARGO_BIN_EXE_gestus"))
}

#[test]
fn plot_writes_a_png_and_a_summary() {
    let dir = std::env::temp_dir().join(format!("gestus-plot-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bml = dir.join("beat.xml");
    let png = dir.join("beat.png");
    std::fs::write(
        &bml,
        r#"<bml xmlns="http://www.bml-initiative.org/bml/bml-1.0" id="b"><gesture id="g" lexeme="BALL" start="0.2"/></bml>"#,
    )
    .unwrap();
    let out = gestus()
        .args([
            "plot",
            bml.to_str().unwrap(),
            "-o",
            png.to_str().unwrap(),
            "--json",
            "--fps",
            "25",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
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
    let bad = gestus()
        .args(["plot", bml.to_str().unwrap(), "-o", png.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(1));
    assert!(
        String::from_utf8_lossy(&bad.stderr).contains("beat.xml:"),
        "{}",
        String::from_utf8_lossy(&bad.stderr)
    );
    std::fs::remove_dir_all(&dir).ok();
}
