//! `gestus realize` and `gestus demo`.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::Args;
use serde_json::json;

use gestus::bml;
use gestus::diag::RonConfig;
use gestus::export::{self, Format};
use gestus::realize::{realize, Assets, Realization};
use gestus::voice::{self, Audio, VoiceConfig, VoiceKind};

use super::assets::AssetArgs;

/// The demo scene, compiled in.
const DEMO_BML: &str = include_str!("../../data/bml/demo.xml");

#[derive(Args, Debug)]
pub struct RealizeArgs {
    /// BML file, or `-` for stdin.
    input: String,
    /// Output file; the format follows the extension (.bvh, .bap, .json, .glb, .gif, .png,
    /// .wav: the speech audio, with `--voice espeak`). Repeatable.
    #[arg(short = 'o', long = "output")]
    outputs: Vec<PathBuf>,
    /// Frames per second.
    #[arg(long, default_value_t = 25.0)]
    fps: f32,
    #[command(flatten)]
    assets: AssetArgs,
    /// Print the run summary as JSON.
    #[arg(long)]
    json: bool,
}

pub fn run(args: &RealizeArgs) -> Result<()> {
    let (origin, doc) = super::read_bml(&args.input)?;
    let assets = args.assets.load()?;
    let r = super::realize_bml(&origin, &doc, &assets, args.fps)?;
    let name = Path::new(&args.input)
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("gestus");
    let audio = speech_audio(&args.outputs, &r)?;
    for out in &args.outputs {
        write_output(out, name, &assets, &r, audio.as_ref())?;
    }
    report(&r, &args.outputs, args.json)
}

/// The demo speaks with the best voice of the build: espeak-ng when built in (and then
/// writes `demo.wav` too), else the rate model.
pub fn demo(dir: &Path) -> Result<()> {
    let doc = bml::parse(DEMO_BML, "<builtin demo.xml>")?;
    let mut assets = Assets::builtin();
    let kind = VoiceKind::best();
    if kind != VoiceKind::Rate {
        assets.schedule.voice = Some(kind.open(&VoiceConfig::builtin())?);
    }
    let r = realize(&doc, &assets, 25.0)?;
    std::fs::create_dir_all(dir).with_context(|| format!("{}: cannot create", dir.display()))?;
    let mut formats = vec!["bvh", "bap", "json", "glb", "gif", "png"];
    if kind != VoiceKind::Rate {
        formats.push("wav");
    }
    let outputs: Vec<PathBuf> = formats
        .iter()
        .map(|ext| dir.join(format!("demo.{ext}")))
        .collect();
    let audio = speech_audio(&outputs, &r)?;
    for out in &outputs {
        write_output(out, "demo", &assets, &r, audio.as_ref())?;
    }
    report(&r, &outputs, false)
}

/// The speech audio when an output is a WAV file, checked before any file is written (a
/// voice without audio writes nothing).
fn speech_audio(outputs: &[PathBuf], r: &Realization) -> Result<Option<Audio>> {
    let mut wav = None;
    for path in outputs {
        let Some(format) = Format::of(path) else {
            bail!(
                "{}: unknown output format (use .bvh, .bap, .json, .glb, .gif, .png or .wav)",
                path.display()
            );
        };
        if format == Format::Wav && wav.is_none() {
            wav = Some(
                r.audio()
                    .with_context(|| format!("{}: cannot write", path.display()))?,
            );
        }
    }
    Ok(wav)
}

fn write_output(
    path: &Path,
    name: &str,
    assets: &Assets,
    r: &Realization,
    audio: Option<&Audio>,
) -> Result<()> {
    let format = Format::of(path).expect("checked by speech_audio");
    let file = File::create(path).with_context(|| format!("{}: cannot create", path.display()))?;
    let mut w = BufWriter::new(file);
    let skel = &assets.skeleton;
    match format {
        Format::Bvh => export::bvh::write(&mut w, skel, &r.recording),
        Format::Bap => export::bap::write(&mut w, name, skel, &r.recording),
        Format::Json => {
            export::json::write(&mut w, skel, &r.recording, &r.feedback(), &r.visemes())
        }
        Format::Glb => export::gltf::write(&mut w, skel, &r.recording),
        Format::Gif => export::preview::gif::write(&mut w, skel, &r.recording),
        Format::Png => export::preview::sheet::write(&mut w, skel, &r.postures.keys),
        Format::Wav => voice::wav::write(&mut w, audio.expect("mixed by speech_audio")),
    }
    .and_then(|()| std::io::Write::flush(&mut w))
    .with_context(|| format!("{}: cannot write", path.display()))
}

fn report(r: &Realization, outputs: &[PathBuf], as_json: bool) -> Result<()> {
    let warnings: Vec<_> = r
        .feedback()
        .into_iter()
        .filter(|f| f.kind == bml::FeedbackKind::Warning)
        .collect();
    let names: Vec<String> = outputs.iter().map(|p| p.display().to_string()).collect();
    if as_json {
        let summary = json!({
            "frames": r.recording.frames(),
            "duration": r.duration(),
            "outputs": names,
            "warnings": warnings,
            "visemes": r.visemes(),
        });
        println!("{summary}");
        return Ok(());
    }
    for w in &warnings {
        eprintln!("warning: {}", serde_json::to_string(w)?);
    }
    println!(
        "{} frames, {:.2} s at {} fps; {} keyframes ({} IK solves, {} parts slerped)",
        r.recording.frames(),
        r.duration(),
        r.recording.fps(),
        r.postures.keys.len(),
        r.postures.ik_solves,
        r.postures.slerp_filled
    );
    for n in &names {
        println!("wrote {n}");
    }
    Ok(())
}
