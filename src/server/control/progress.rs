//! Planning and progress: planning jobs to the clip builder as schedules change or
//! windows run out, built clips to the frame thread, and block and sync-point progress
//! as the frame clock passes them (never ahead of the frames that show it).

use std::sync::mpsc::TrySendError;
use std::sync::Arc;
use std::time::Instant;

use super::super::clip_builder::{self, Built, Job};
use super::super::stage::StageCommand;
use super::admit::forget;
use super::{Character, Control, KEEP_FINISHED};
use crate::bml::FeedbackKind;
use crate::engine::AgentId;

impl Control {
    pub(super) fn install(&mut self, built: Built) {
        let (dt, frame) = (self.dt(), self.links.clock.frame());
        let Some(ch) = self
            .characters
            .get_mut(built.agent)
            .and_then(Option::as_mut)
        else {
            return;
        };
        let name = ch.name.clone();
        if let Some(since) = ch.building.take() {
            let took = since.elapsed().as_secs_f64();
            self.build_wall = took.max(0.9 * self.build_wall + 0.1 * took);
        }
        // The frame thread installs the clip in its next frame but one at the latest,
        // or at the clip's start if that is later.
        ch.shown = ch.shown.max(built.changes);
        ch.shown_from = ((built.epoch / dt).round() as u64).max(frame + 2);
        if let Some(clip) = built.clip {
            ch.playing = (Arc::clone(&clip), built.epoch);
            ch.until = built.until;
            let scene = &self.scene;
            let tracks = built
                .tracking
                .iter()
                .filter_map(|t| Some((t.clone(), scene.slot(&t.name)?)))
                .collect();
            ch.tracking = built.tracking;
            let command = StageCommand::Install {
                agent: built.agent,
                clip,
                epoch: built.epoch,
                tracks,
            };
            let _ = self.links.stage.send(command);
        }
        for w in built.warnings {
            let w = w.for_character(Some(&name));
            self.feedback_to_audience(built.agent, &w);
        }
    }

    /// Sends a planning job for each character whose schedule changed, or whose planned
    /// window ends soon, with none in flight.
    /// Each clip starts [`Control::lead`] frames ahead (and waits there in the frame
    /// thread), planned from the pose the playing clip will have then; one that is
    /// still waiting is not replanned until it plays.
    pub(super) fn dispatch_builds(&mut self, now: f64) {
        let epoch = self.effective();
        let due = |ch: &Character| {
            let wanted = ch.dirty || ch.until - clip_builder::LEAD <= now;
            wanted && ch.building.is_none() && ch.playing.1 <= now
        };
        if !self.characters.iter().flatten().any(due) {
            return;
        }
        for (agent, c) in self.characters.iter().enumerate() {
            if let (Some(c), Some(p)) = (c, self.links.heads.get(agent)) {
                self.scene.set(c.head, p);
            }
        }
        let scene = self.scene.snapshot();
        for ch in self.characters.iter_mut().flatten() {
            if !due(ch) {
                continue;
            }
            let (behaviours, until) = clip_builder::window(ch.realizer.behaviours(), epoch);
            let settled = ch
                .realizer
                .behaviours()
                .filter(|b| b.interrupted_at.is_none() && clip_builder::is_shift(&b.kind))
                .filter(|b| b.end() > ch.settled_until && b.end() <= epoch)
                .cloned()
                .collect();

            let job = Job {
                agent: ch.agent,
                epoch,
                behaviours,
                playing: (Arc::clone(&ch.playing.0), ch.playing.1),
                fresh: std::mem::take(&mut ch.fresh),
                seen_until: ch.seen_until,
                until,
                changes: ch.changes,
                settled,
                tracking: ch.tracking.clone(),
                character: ch.name.as_str().into(),
                scene: Arc::clone(&scene),
            };
            match self.links.jobs.try_send(job) {
                Ok(()) => {
                    (ch.dirty, ch.building) = (false, Some(Instant::now()));
                    ch.seen_until = ch.seen_until.max(until.min(epoch + clip_builder::WINDOW));
                }
                Err(TrySendError::Full(job)) => ch.fresh = job.fresh,
                Err(TrySendError::Disconnected(_)) => return,
            }
        }
    }

    /// Block and sync-point progress up to `now`, to each character's audience.
    pub(super) fn report_progress(&mut self, now: f64) {
        for agent in 0..self.characters.len() {
            self.progress_of(agent, now);
        }
    }

    /// The progress of the character on `agent` up to `now`, to its audience; blocks that
    /// ended are counted off their clients, and old finished ones forgotten.
    pub(super) fn progress_of(&mut self, agent: AgentId, now: f64) {
        let prev = now - self.dt();
        let frame = self.links.clock.frame();
        let Some(ch) = self.characters[agent].as_mut() else {
            return;
        };
        if !ch.shows_schedule(frame) {
            return;
        }
        self.progress.clear();
        ch.realizer.advance(prev, now, &mut self.progress);
        if self.progress.is_empty() {
            return;
        }
        let mut ended = Vec::new();
        for fb in &self.progress {
            let block = fb.id.strip_suffix(":end");
            if let (FeedbackKind::BlockProgress, Some(block)) = (fb.kind, block) {
                if let Some(q) = ch.blocks.iter_mut().find(|q| !q.ended && q.id == block) {
                    q.ended = true;
                    ended.push(q.client);
                }
            }
        }
        if !ended.is_empty() {
            let forgotten = ch.realizer.forget_finished(KEEP_FINISHED);
            forget(ch, &forgotten);
        }
        self.ended(ended);
        let progress = std::mem::take(&mut self.progress);
        for fb in &progress {
            self.feedback_to_audience(agent, fb);
        }
        self.progress = progress;
    }
}
