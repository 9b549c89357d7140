//! What the frame thread publishes about time: the last frame sent ([`Clock`]) and each
//! recent frame's wall and CPU time ([`FrameTimes`]), written without locking and read by
//! the control thread; and the server threads' scheduling priorities.

use std::sync::atomic::{AtomicU32, AtomicU64, Ordering};
use std::time::Duration;

use super::protocol::STATS_FRAMES;

/// The last frame sent, as the control thread reads it (its global time is `frame / fps`).
#[derive(Debug, Default)]
pub(crate) struct Clock(AtomicU64);

impl Clock {
    pub(crate) fn frame(&self) -> u64 {
        self.0.load(Ordering::Acquire)
    }

    /// Frame `frame` was sent (the frame thread's only write).
    pub(super) fn publish(&self, frame: u64) {
        self.0.store(frame, Ordering::Release);
    }
}

/// The frame thread's recent timings, written by it each frame without locking, read by
/// the control thread for `stats`.
pub(crate) struct FrameTimes {
    /// Frames recorded so far (the newest is `recorded - 1`).
    recorded: AtomicU64,
    /// Per frame, in microseconds: wall time since the previous frame began, wall time of
    /// the frame's work, CPU time of the frame thread in it (0 where unknown).
    interval: Vec<AtomicU32>,
    work: Vec<AtomicU32>,
    cpu: Vec<AtomicU32>,
}

/// One frame's timings, microseconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct FrameTime {
    pub frame: u64,
    pub interval_us: u32,
    pub work_us: u32,
    pub cpu_us: u32,
}

impl Default for FrameTimes {
    fn default() -> Self {
        let ring = || (0..STATS_FRAMES).map(|_| AtomicU32::new(0)).collect();
        FrameTimes {
            recorded: AtomicU64::new(0),
            interval: ring(),
            work: ring(),
            cpu: ring(),
        }
    }
}

impl FrameTimes {
    pub(super) fn record(&self, frame: u64, interval_us: u32, work_us: u32, cpu_us: u32) {
        let i = (frame % STATS_FRAMES as u64) as usize;
        self.interval[i].store(interval_us, Ordering::Relaxed);
        self.work[i].store(work_us, Ordering::Relaxed);
        self.cpu[i].store(cpu_us, Ordering::Relaxed);
        self.recorded.store(frame + 1, Ordering::Release);
    }

    /// The timings of the frames after `since` (all kept if `None`), oldest first. The
    /// first frame has no interval and is left out.
    pub(crate) fn since(&self, since: Option<u64>) -> Vec<FrameTime> {
        let end = self.recorded.load(Ordering::Acquire);
        let kept = end.saturating_sub(STATS_FRAMES as u64 - 1).max(1);
        let first = since.map_or(kept, |s| (s + 1).max(kept));
        (first..end)
            .map(|frame| {
                let i = (frame % STATS_FRAMES as u64) as usize;
                FrameTime {
                    frame,
                    interval_us: self.interval[i].load(Ordering::Relaxed),
                    work_us: self.work[i].load(Ordering::Relaxed),
                    cpu_us: self.cpu[i].load(Ordering::Relaxed),
                }
            })
            .collect()
    }
}

/// CPU time this thread has used, where the platform tells.
pub(super) fn thread_cpu() -> Option<Duration> {
    #[cfg(unix)]
    {
        let mut ts = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: clock_gettime writes only the struct passed.
        let ok = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) } == 0;
        ok.then(|| Duration::new(ts.tv_sec as u64, ts.tv_nsec as u32))
    }
    #[cfg(not(unix))]
    {
        None
    }
}

/// The frame thread's nice value (see [`raise_priority`]).
pub(super) const FRAME_NICE: i32 = -10;
/// The control thread's and the clip builder's: a change is planned and reported in
/// time on a loaded machine, yet a frame that is due comes first.
pub(crate) const PLANNING_NICE: i32 = -5;

/// Raises this thread's scheduling priority to `nice` where the process may (root,
/// CAP_SYS_NICE, or an RLIMIT_NICE that allows it), so that on a loaded machine the
/// server's threads wait less for a core; elsewhere the priority stays as it was.
pub(crate) fn raise_priority(nice: i32) {
    #[cfg(target_os = "linux")]
    // SAFETY: gettid and setpriority touch no memory; a refusal leaves the priority.
    unsafe {
        let tid = libc::syscall(libc::SYS_gettid) as libc::id_t;
        libc::setpriority(libc::PRIO_PROCESS, tid, nice);
    }
    #[cfg(not(target_os = "linux"))]
    let _ = nice;
}

/// `d` in whole microseconds, saturating.
pub(super) fn micros(d: Duration) -> u32 {
    u32::try_from(d.as_micros()).unwrap_or(u32::MAX)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_times_keep_the_newest_and_answer_since_a_frame() {
        let times = FrameTimes::default();
        assert!(times.since(None).is_empty());
        let n = STATS_FRAMES as u64 + 10;
        for f in 0..n {
            times.record(f, f as u32, 2 * f as u32, 3);
        }
        let all = times.since(None);
        assert_eq!(all.len(), STATS_FRAMES - 1);
        assert_eq!(all.last().unwrap().frame, n - 1);
        assert_eq!(all.last().unwrap().work_us, 2 * (n as u32 - 1));
        let recent = times.since(Some(n - 4));
        assert_eq!(
            recent.iter().map(|t| t.interval_us).collect::<Vec<_>>(),
            [n as u32 - 3, n as u32 - 2, n as u32 - 1]
        );
        assert!(times.since(Some(n)).is_empty());
    }
}
