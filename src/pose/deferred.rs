//! Parts a lazy gathering deferred (paper §3.3): at a keyframe without a slot of their
//! own they take the slerp between the key postures where they were solved.

use super::keypose::{KeyPostures, EVERY_FRAME};
use crate::body::JointId;
use crate::gather::Gathered;
use crate::targeting::{BodyPart, PARTS};

/// Slerps each deferred part's joints between the keyframes where it was solved.
pub(super) fn fill_deferred(
    part_joints: &[Vec<JointId>; PARTS],
    gathered: &Gathered,
    out: &mut KeyPostures,
) {
    for part in BodyPart::ALL
        .into_iter()
        .filter(|p| !EVERY_FRAME.contains(p))
    {
        let solved: Vec<usize> = (0..gathered.frames.len())
            .filter(|&k| gathered.frames[k].parts[part.index()].is_some())
            .collect();
        if solved.is_empty() {
            continue;
        }
        for k in 0..gathered.frames.len() {
            if gathered.frames[k].parts[part.index()].is_some() {
                continue;
            }
            let next = solved.partition_point(|&s| s < k);
            let (p, n) = match (
                next.checked_sub(1).map(|i| solved[i]),
                solved.get(next).copied(),
            ) {
                (Some(p), Some(n)) => (p, n),
                (Some(p), None) => (p, p),
                (None, Some(n)) => (n, n),
                (None, None) => continue,
            };
            let (tp, tn, tk) = (out.keys[p].0, out.keys[n].0, out.keys[k].0);
            let s = if n == p {
                0.0
            } else {
                ((tk - tp) / (tn - tp)).clamp(0.0, 1.0)
            };
            for &j in &part_joints[part.index()] {
                let q = out.keys[p].1.local[j].slerp(out.keys[n].1.local[j], s);
                out.keys[k].1.local[j] = q;
            }
            out.slerp_filled += 1;
        }
    }
}
