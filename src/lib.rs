//! gestus: expressive body animation from BML for conversational agents and crowds.
//!
//! The modules follow the pipeline of Huang & Pelachaud (IVA 2012), in order: `bml`
//! (parse, schedule) → `plan` (targeting) → `gather` → `pose` (FK, IK, key postures) →
//! `engine` (frames) → `export`; `skeleton` and `lexicon` are the data the stages read.
//! See `docs/architecture.md` for the data flow.

pub mod bml;
pub mod crowd;
pub mod diag;
pub mod engine;
pub mod export;
pub mod expressivity;
pub mod gather;
pub mod lexicon;
pub mod plan;
pub mod pose;
pub mod profile;
pub mod realize;
pub mod server;
pub mod skeleton;
