//! gestus: expressive body animation from BML for conversational agents and crowds.
//!
//! The pipeline of Huang & Pelachaud (IVA 2012), one module per stage, each a function of
//! the typed data the stage before it made (`docs/pipeline.md` gives the formulas):
//!
//! | stage | call | gives |
//! |---|---|---|
//! | parse | [`bml::parse`] | [`bml::Document`]: typed behaviours, warnings with `line:col` |
//! | schedule | [`bml::schedule`], or [`bml::Realizer`] for streams | [`bml::Schedule`]: absolute sync times, feedback |
//! | targeting | [`targeting::plan`] | [`targeting::MotionPlan`]: a key track per body part |
//! | gathering | [`gather::gather`] | [`gather::Gathered`]: full-body keyframes |
//! | posture generation | [`pose::PostureSolver::solve`] | [`pose::KeyPostures`] |
//! | frames | [`engine::Clip`], [`engine::Engine::step`] | poses of many agents per frame, [`engine::Recording`] |
//! | output | [`export`] | BVH, BAP, JSON, glTF, GIF and PNG |
//!
//! The drivers run the whole chain: [`realize::realize`] one document for one agent,
//! [`realize::Planner`] documents into clips, [`crowd::Crowd`] thousands of agents under a
//! frame budget, [`server::Server`] a realizer streaming frames and feedback over TCP
//! (`docs/interface.md`). Inputs come from files or the built-in data
//! ([`realize::Assets::builtin`]): the body ([`body::Skeleton`]), the lexicons
//! ([`lexicon`]) and the settings ([`expressivity::ExpressivityConfig`],
//! [`gather::GatherConfig`], [`crowd::CrowdConfig`]).
//!
//! ```
//! use gestus::{bml, export, realize};
//!
//! let xml = r#"<bml xmlns="http://www.bml-initiative.org/bml/bml-1.0" id="bml1">
//!     <gesture id="g1" lexeme="BEAT" start="0.2"/>
//! </bml>"#;
//! let doc = bml::parse(xml, "example.xml")?;
//! let assets = realize::Assets::builtin();
//! let r = realize::realize(&doc, &assets, 25.0)?;
//! let mut bvh = Vec::new();
//! export::bvh::write(&mut bvh, &assets.skeleton, &r.recording)?;
//! assert!(r.recording.frames() > 1);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! Modules are layered, each importing only the ones below it (`docs/architecture.md`,
//! "Layers"; checked by `tests/layers.rs`): errors (`diag`), profiling (`profile`) and
//! the machine's description (`host`) → the body → the arm solvers (`ik`) and the
//! scene's named targets (`scene`) → the stages in the paper's order → the engine → the
//! drivers → exporters and the server.

#![warn(missing_docs, unreachable_pub)]

pub mod bml;
pub mod body;
pub mod crowd;
pub mod diag;
pub mod engine;
pub mod export;
pub mod expressivity;
pub mod gather;
pub mod host;
pub mod ik;
mod lanes;
pub mod lexicon;
pub mod pose;
pub mod profile;
pub mod realize;
pub mod scene;
pub mod server;
pub mod targeting;
pub mod voice;
