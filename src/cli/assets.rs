//! The asset options every realising command shares: body, lexicon, configs, mode.

use std::path::PathBuf;
use std::sync::Arc;

use anyhow::Result;
use clap::{Args, ValueEnum};

use gestus::bml::ScheduleConfig;
use gestus::body;
use gestus::diag::RonConfig;
use gestus::expressivity::{ExpressivityConfig, RealizationMode};
use gestus::gather::GatherConfig;
use gestus::lexicon::{greta, Lexicon, PostureLexicon};
use gestus::realize::Assets;
use gestus::scene::Scene;
use gestus::voice::{VoiceConfig, VoiceKind};

/// The realisation mode (`data/config/expressivity.ron` documents both).
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum Mode {
    /// Mass-spring IK at key postures, slerp between them (the paper).
    KeyPostures,
    /// IK every frame on the TCB wrist path.
    PerFrameIk,
}

#[derive(Args, Debug, Default)]
pub struct AssetArgs {
    #[command(flatten)]
    character: CharacterArg,
    /// Skeleton: gestus RON (.ron) or Greta XML (.xml).
    #[arg(long)]
    skeleton: Option<PathBuf>,
    /// Gesture lexicon: gestus RON (.ron), or a Greta gestuary (.xml) imported with the
    /// Greta hand shapes, rest poses, head and torso lexicons found beside it.
    #[arg(long, alias = "greta")]
    lexicon: Option<PathBuf>,
    /// Gathering config (RON, see data/config/gathering.ron).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Expressivity config (RON, see data/config/expressivity.ron).
    #[arg(long)]
    expressivity: Option<PathBuf>,
    /// Realisation mode (default: the expressivity config's).
    #[arg(long, value_enum)]
    mode: Option<Mode>,
    /// Posture lexicon (RON, see data/lexicon/posture.ron).
    #[arg(long)]
    postures: Option<PathBuf>,
    /// Scene: named targets and character placements (RON, see data/scene/example.ron).
    #[arg(long)]
    scene: Option<PathBuf>,
    #[command(flatten)]
    voice: VoiceArgs,
}

/// The voice back end (`src/voice` describes both).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ValueEnum)]
pub enum VoiceChoice {
    /// A speaking-rate model: word and marker times, no audio.
    #[default]
    Rate,
    /// espeak-ng: times from the synthesized audio, and the audio (needs a build with
    /// `--features voice-espeak`).
    Espeak,
}

/// The voice options of every command that times speech.
#[derive(Args, Debug, Default)]
pub struct VoiceArgs {
    /// The voice that times speech and speaks it.
    #[arg(long, value_enum, default_value_t)]
    voice: VoiceChoice,
    /// Voice settings (RON, see data/config/voice.ron).
    #[arg(long)]
    voice_config: Option<PathBuf>,
}

impl VoiceArgs {
    /// `cfg` speaking with the chosen voice and settings; espeak-ng fails with how to
    /// build it in when it is not.
    pub fn apply(&self, cfg: &mut ScheduleConfig) -> Result<()> {
        let config = match &self.voice_config {
            Some(path) => VoiceConfig::load(path)?,
            None => VoiceConfig::builtin(),
        };
        cfg.speech_words_per_minute = config.words_per_minute;
        cfg.voice = match self.voice {
            VoiceChoice::Rate => None,
            VoiceChoice::Espeak => Some(VoiceKind::Espeak.open(&config)?),
        };
        Ok(())
    }
}

/// A Greta character, for every command that realises (`crowd` takes only this).
#[derive(Args, Debug, Default)]
pub struct CharacterArg {
    /// A Greta character `.ini` (Camille.ini): its skeleton, gestuary, hand shapes, rest
    /// poses, head and torso lexicons, found from the paths it names (--skeleton and
    /// --lexicon replace its own).
    #[arg(long)]
    character: Option<PathBuf>,
}

impl CharacterArg {
    /// The built-in assets with the character's body and lexicons, unless `skeleton` or
    /// `lexicon` are given otherwise (they are loaded by the caller).
    pub fn load(&self, skeleton: bool, lexicon: bool) -> Result<Assets> {
        let mut assets = Assets::builtin();
        let Some(path) = &self.character else {
            return Ok(assets);
        };
        let character = greta::Character::load(path)?;
        if let (Some(src), false) = (&character.skeleton, skeleton) {
            assets.skeleton = Arc::new(body::from_greta_xml(&src.text, &src.origin)?);
        }
        if !lexicon {
            import_greta(&mut assets, &character.sources)?;
        }
        Ok(assets)
    }
}

/// Imports Greta lexicons into `assets` for its skeleton, printing what did not map.
fn import_greta(assets: &mut Assets, sources: &greta::GretaSources) -> Result<()> {
    let imported = greta::import(sources, &assets.skeleton)?;
    for note in &imported.notes {
        eprintln!("note: {note}");
    }
    assets.lexicon = imported.lexicon;
    assets.torso.extend(imported.torso);
    Ok(())
}

impl AssetArgs {
    /// The built-in assets with the given files and choices swapped in.
    pub fn load(&self) -> Result<Assets> {
        let mut assets = self
            .character
            .load(self.skeleton.is_some(), self.lexicon.is_some())?;
        if self.skeleton.is_some() {
            assets.skeleton = super::load_skeleton(self.skeleton.as_deref())?;
        }
        if let Some(path) = &self.lexicon {
            if super::is_xml(path) {
                import_greta(&mut assets, &greta::GretaSources::from_dir_of(path)?)?;
            } else {
                assets.lexicon = Lexicon::load(path)?;
            }
        }
        if let Some(path) = &self.config {
            assets.gathering = GatherConfig::load(path)?;
        }
        if let Some(path) = &self.expressivity {
            assets.expressivity = ExpressivityConfig::load(path)?;
        }
        if let Some(path) = &self.postures {
            assets.postures = PostureLexicon::load(path)?;
        }
        if let Some(path) = &self.scene {
            assets.set_scene(Scene::load(path)?);
        }
        if let Some(mode) = self.mode {
            assets.expressivity.mode = match mode {
                Mode::KeyPostures => RealizationMode::KeyPostures,
                Mode::PerFrameIk => RealizationMode::PerFrameIk,
            };
        }
        self.voice.apply(&mut assets.schedule)?;
        Ok(assets)
    }
}
