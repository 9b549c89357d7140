//! The whole pipeline for one agent: BML → schedule → plan → gather → key postures →
//! clip → frames. Crowds run the same stages per agent (see `engine`).

use std::sync::Arc;

use crate::bml::{self, Document, Feedback, Schedule, ScheduleConfig};
use crate::engine::{Clip, ClipError, Ease, Engine, Recording};
use crate::gather::{self, GatherConfig, Gathered};
use crate::lexicon::{GestureSpace, Lexicon};
use crate::plan::{self, PlanWarning};
use crate::pose::keypose::{KeyPostures, PostureSolver};
use crate::skeleton::Skeleton;

/// Everything a realisation reads besides the BML: body, lexicon and settings.
#[derive(Debug, Clone)]
pub struct Assets {
    pub skeleton: Arc<Skeleton>,
    pub lexicon: Lexicon,
    pub gathering: GatherConfig,
    pub schedule: ScheduleConfig,
}

impl Assets {
    /// The built-in body, lexicon and settings.
    pub fn builtin() -> Assets {
        Assets {
            skeleton: Arc::new(Skeleton::default_body()),
            lexicon: Lexicon::builtin(),
            gathering: GatherConfig::builtin(),
            schedule: ScheduleConfig::default(),
        }
    }
}

/// Why a realisation failed (input problems are warnings, not errors).
#[derive(Debug, thiserror::Error)]
pub enum RealizeError {
    #[error("skeleton `{0}` has no H-ANIM arms (l_/r_ shoulder, elbow, wrist)")]
    NoGestureSpace(String),
    #[error("fps must be finite and within 1..=1000, got {0}")]
    Fps(f32),
    #[error("building the clip: {0}")]
    Clip(#[from] ClipError),
}

/// The result of realising a document.
#[derive(Debug)]
pub struct Realization {
    pub schedule: Schedule,
    pub plan_warnings: Vec<PlanWarning>,
    pub gathered: Gathered,
    pub postures: KeyPostures,
    pub recording: Recording,
}

impl Realization {
    /// Seconds of animation.
    pub fn duration(&self) -> f32 {
        (self.recording.frames().saturating_sub(1)) as f32 / self.recording.fps
    }

    /// Scheduler feedback plus planner warnings, as BML warning feedback.
    pub fn feedback(&self) -> Vec<Feedback> {
        let mut all = self.schedule.feedback.clone();
        all.extend(self.plan_warnings.iter().map(|w| {
            Feedback::warning(
                bml::WarningType::CannotCreateBehavior,
                &w.id,
                &w.text,
                w.pos,
            )
        }));
        all
    }
}

/// A document planned into a clip, ready to play.
#[derive(Debug)]
pub struct Planned {
    pub schedule: Schedule,
    pub plan_warnings: Vec<PlanWarning>,
    pub gathered: Gathered,
    pub postures: KeyPostures,
    pub clip: Arc<Clip>,
    /// When the document's last block ends (seconds; at least the clip's duration).
    pub end: f32,
}

/// The stages from BML to a clip, with their per-skeleton lookups made once: build one
/// per asset set and plan any number of documents with it.
#[derive(Debug, Clone)]
pub struct Planner {
    space: GestureSpace,
    solver: PostureSolver,
}

impl Planner {
    pub fn new(assets: &Assets) -> Result<Planner, RealizeError> {
        let skel = &assets.skeleton;
        let space = GestureSpace::of(skel)
            .ok_or_else(|| RealizeError::NoGestureSpace(skel.name.clone()))?;
        Ok(Planner {
            space,
            solver: PostureSolver::new(skel),
        })
    }

    /// Schedules, targets, gathers and solves the key postures of `doc`.
    pub fn plan(&self, doc: &Document, assets: &Assets) -> Result<Planned, RealizeError> {
        let skel = &assets.skeleton;
        let schedule = bml::schedule(doc, &bml::DefaultTiming, &assets.schedule);
        let motion = plan::plan(&schedule.behaviours, &assets.lexicon, &self.space);
        let gathered = gather::gather(&motion, &assets.gathering);
        let postures = self.solver.solve(skel, &assets.lexicon, &gathered);
        let rest = crate::pose::Pose::rest(skel);
        let mut keys: Vec<(f32, &crate::pose::Pose, Ease)> = postures
            .keys
            .iter()
            .map(|(t, p)| (*t, p, Ease::InOutSine))
            .collect();
        if keys.is_empty() {
            keys.push((0.0, &rest, Ease::Linear));
        }
        let clip = Arc::new(Clip::new(skel.len(), &keys)?);
        let end = schedule
            .blocks
            .iter()
            .map(|b| b.end as f32)
            .fold(clip.duration(), f32::max)
            .max(0.0);
        Ok(Planned {
            schedule,
            plan_warnings: motion.warnings,
            gathered,
            postures,
            clip,
            end,
        })
    }
}

/// Realises `doc` at `fps` frames per second.
pub fn realize(doc: &Document, assets: &Assets, fps: f32) -> Result<Realization, RealizeError> {
    if !(fps.is_finite() && (1.0..=1000.0).contains(&fps)) {
        return Err(RealizeError::Fps(fps));
    }
    let planned = Planner::new(assets)?.plan(doc, assets)?;
    let skel = &assets.skeleton;
    let frames = (planned.end * fps).round() as usize + 1;
    let mut engine = Engine::new(Arc::clone(skel));
    let agent = engine.add_agent(Arc::clone(&planned.clip));
    let mut recording = Recording::with_capacity(fps, skel.len(), frames);
    engine.play(frames, 1.0 / fps, |e| recording.capture(e, agent));
    Ok(Realization {
        schedule: planned.schedule,
        plan_warnings: planned.plan_warnings,
        gathered: planned.gathered,
        postures: planned.postures,
        recording,
    })
}
