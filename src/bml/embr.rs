//! What EMBR's BML says beyond BML 1.0's words: sync points bound by `before(…)` and
//! `after(…)`, and an `agent` on each behaviour.

use super::ast::{Behaviour, Constraint, ConstraintKind};
use super::block::BlockCtx;
use super::feedback::WarningType;
use super::time_ref::{SyncRef, TimeRef};
use compact_str::format_compact;

/// `start="before(g1:stroke)"` on `b`: its sync point `sync` lies before (or after) the
/// one named, a `<before>`/`<after>` constraint of the block.
pub(super) fn inequality(
    cx: &mut BlockCtx,
    b: &Behaviour,
    sync: &str,
    before: bool,
    inner: &str,
    at: usize,
) {
    let reference = match TimeRef::parse(inner).map(|t| t.within(&cx.id)) {
        Ok(t) => t,
        Err(e) => {
            let text = format!("{sync}: {e}; ignored");
            return cx.warn(WarningType::ParsingFailure, Some(&b.id), text, at);
        }
    };
    let own = TimeRef::Sync(SyncRef {
        block: None,
        behaviour: b.id.clone(),
        sync: sync.into(),
        offset: 0.0,
        written: None,
    });
    let pos = (cx.pos)(at);
    cx.inequalities.push(Constraint {
        id: format_compact!("{}.{sync}", b.id),
        kind: if before {
            ConstraintKind::Before
        } else {
            ConstraintKind::After
        },
        reference: Some(reference),
        syncs: vec![(own, pos)],
        required: b.required,
        pos,
    });
}

/// A behaviour's `agent`: the block's character plays it; another one is warned.
pub(super) fn check_agent(cx: &mut BlockCtx, behaviour: &str, agent: &str, at: usize) {
    let Some(block_agent) = cx.character.clone().filter(|a| a != agent) else {
        return;
    };
    let text =
        format!("agent '{agent}' differs from the block's '{block_agent}': played by the block's");
    cx.warn(
        WarningType::CustomAttributeNotSupported,
        Some(behaviour),
        text,
        at,
    );
}
