//! gestus: expressive body animation from BML for conversational agents and crowds.
//!
//! The modules follow the pipeline of Huang & Pelachaud (IVA 2012); see
//! `docs/architecture.md` for the data flow.

pub mod diag;
pub mod engine;
pub mod export;
pub mod gather;
pub mod lexicon;
pub mod plan;
pub mod pose;
pub mod realize;
pub mod skeleton;
