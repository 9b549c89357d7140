//! The CLI writes previews by extension: GIF and PNG from `realize`, both beside the text
//! formats from `demo` (their layout is checked by `export::preview`'s unit tests).

#[path = "support/cli.rs"]
mod cli;
use cli::{gestus_ok, temp_dir};

const WAVE: &str = r#"<bml xmlns="http://www.bml-initiative.org/bml/bml-1.0" id="b1">
  <gesture id="g1" lexeme="WAVE" mode="RIGHT_HAND" start="0"/>
  <head id="h1" lexeme="NOD" start="0.2"/>
</bml>"#;

#[test]
fn realize_writes_gif_and_png_by_extension() {
    let dir = temp_dir("preview");
    let input = dir.join("wave.xml");
    std::fs::write(&input, WAVE).unwrap();
    let (g, p) = (dir.join("w.gif"), dir.join("w.PNG"));
    gestus_ok(&[
        "realize",
        input.to_str().unwrap(),
        "-o",
        g.to_str().unwrap(),
        "-o",
        p.to_str().unwrap(),
    ]);
    let gif = std::fs::read(&g).unwrap();
    let mut frames = gif::DecodeOptions::new().read_info(&gif[..]).unwrap();
    let mut count = 0;
    while frames.read_next_frame().unwrap().is_some() {
        count += 1;
    }
    assert!(count > 10, "{count} frames");
    let png = std::fs::read(&p).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn demo_writes_glb_gif_and_png_besides_the_text_formats() {
    let dir = temp_dir("preview-demo");
    let out = gestus_ok(&["demo", "--out", dir.to_str().unwrap()]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    for ext in ["bvh", "bap", "json", "glb", "gif", "png"] {
        let path = dir.join(format!("demo.{ext}"));
        assert!(
            stdout.contains(&path.display().to_string()),
            "{ext} not reported"
        );
        assert!(path.metadata().unwrap().len() > 1000, "{ext} tiny");
    }
    assert_eq!(&std::fs::read(dir.join("demo.glb")).unwrap()[..4], b"glTF");
    let _ = std::fs::remove_dir_all(&dir);
}
