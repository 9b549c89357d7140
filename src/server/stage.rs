//! The frame thread: a fixed-rate loop that owns the engine, one agent per character,
//! and every client's pool of frame buffers.
//!
//! Per frame: apply what the control thread sent (agents, clips, speeches,
//! subscriptions), send the frame and its speech audio to subscribers, step the engine,
//! publish the frame's number and times.
//! Nothing here schedules, plans or parses, so a heavy submission cannot stretch a
//! frame; sockets are never touched either: frames go into bounded per-client queues
//! that writer threads drain. A frame reuses its buffers (pose, text, pooled frame
//! messages), so steady playback allocates nothing.

use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::sync::mpsc::Receiver;
use std::sync::Arc;
use std::time::{Duration, Instant};

use glam::{Quat, Vec3};

use super::audio::{SpeechTrack, Spoken};
use super::connection::{ClientId, Frames};
use super::protocol::{self, FrameFormat, FrameHeader};
use super::timing::{micros, raise_priority, thread_cpu, Clock, FrameTimes, FRAME_NICE};
use crate::bml::Id;
use crate::body::{JointId, Skeleton};
use crate::engine::{AgentId, Clip, Engine};
use crate::export::bap;
use crate::pose::LookAt;
use crate::scene::Placement;
use crate::targeting::Tracking;

/// Room for a frame's audio message, bytes: 1/25 s of 48 kHz PCM (a longer one grows
/// the buffer once).
const AUDIO_BYTES: usize = 4096;
/// When the loop falls further behind the wall clock than this, it stops catching up.
const MAX_LAG: Duration = Duration::from_millis(500);
/// Most control commands applied in one frame; the rest wait for the next.
const MAX_COMMANDS_PER_FRAME: usize = 1024;

/// What the control thread asks of the frame thread.
pub(crate) enum StageCommand {
    /// Agent `agent` plays `clip` from its start: a new agent (the next id) or one whose
    /// character was released; it stands at `placement`, its head in scene slot `head`.
    Agent {
        agent: AgentId,
        clip: Arc<Clip>,
        placement: Placement,
        head: usize,
    },
    /// `agent` plays `clip`, whose time 0 is global time `epoch`, from then on (at once,
    /// from where it has got to, if that has passed).
    /// `tracks`: where the clip looks at named targets, with the targets' scene slots.
    Install {
        agent: AgentId,
        clip: Arc<Clip>,
        epoch: f64,
        tracks: Tracks,
    },
    /// `agent` says `spoken` (one block's speeches, global times).
    Speak { agent: AgentId, spoken: Vec<Spoken> },
    /// `agent`'s speeches of block `block` stop at global time `at`.
    Cut { agent: AgentId, block: Id, at: f64 },
    /// Scene slot `slot` (an object) is at `point` (world) from now on.
    Point { slot: usize, point: Vec3 },
    /// A client's frame pool.
    Frames { client: ClientId, frames: Frames },
    /// `client` receives `agent`'s frames in `format` from the next frame on (none: no
    /// more), and its speech audio if `audio`.
    Subscribe {
        agent: AgentId,
        client: ClientId,
        format: FrameFormat,
        audio: bool,
    },
    /// The agent's character was released: it sends no more frames.
    Release { agent: AgentId },
    /// A client is gone.
    Forget { client: ClientId },
}

/// Where a clip looks at named targets, with the targets' scene slots.
type Tracks = Vec<(Tracking, usize)>;

/// What the frame thread keeps per agent.
struct Agent {
    /// Global time of its clip's start.
    epoch: f64,
    /// A clip that takes over at its start (global time), once that comes, with its
    /// tracks.
    waiting: Option<(Arc<Clip>, f64, Tracks)>,
    subscribers: Vec<(ClientId, FrameFormat)>,
    /// Clients that receive its speech audio.
    listeners: Vec<ClientId>,
    /// What it says, on the global timeline.
    voice: SpeechTrack,
    /// Where it stands in the scene, and its head's slot.
    placement: Placement,
    head: usize,
    /// Where its clip looks at named targets.
    tracks: Tracks,
}

/// Each agent's head in the world, written by the frame thread every frame and read by
/// the control thread for planning jobs (f32 bits: no lock).
pub(crate) struct Heads(Vec<[AtomicU32; 3]>);

impl Heads {
    /// Room for agents `0..agents`.
    pub(crate) fn new(agents: usize) -> Heads {
        Heads((0..agents).map(|_| Default::default()).collect())
    }

    fn set(&self, agent: AgentId, p: Vec3) {
        if let Some(h) = self.0.get(agent) {
            for (a, v) in h.iter().zip(p.to_array()) {
                a.store(v.to_bits(), Ordering::Relaxed);
            }
        }
    }

    /// Where agent `agent`'s head was in the last frame.
    pub(crate) fn get(&self, agent: AgentId) -> Option<Vec3> {
        let h = self.0.get(agent)?;
        Some(Vec3::from_array(
            h.each_ref()
                .map(|a| f32::from_bits(a.load(Ordering::Relaxed))),
        ))
    }
}

/// The frame thread's state.
pub(crate) struct Stage {
    fps: f32,
    time_scale: f64,
    engine: Engine,
    agents: Vec<Agent>,
    sinks: HashMap<ClientId, Frames>,
    commands: Receiver<StageCommand>,
    clock: Arc<Clock>,
    times: Arc<FrameTimes>,
    bap: bap::Encoder,
    frame: u64,
    skeleton: Arc<Skeleton>,
    /// Named targets' world points by scene slot (objects, and each agent's head).
    points: Vec<Vec3>,
    heads: Arc<Heads>,
    look: Option<LookAt>,
    /// The joints whose midpoint is a character's head (the eyes, or the skull base).
    head_joints: [JointId; 2],
    // Per-frame scratch, sized once.
    local: Vec<Quat>,
    world: Vec<Vec3>,
    text: String,
    /// This frame's audio message of one agent.
    audio: Vec<u8>,
    gone: Vec<ClientId>,
}

impl Stage {
    pub(crate) fn new(
        fps: f32,
        time_scale: f64,
        skeleton: Arc<Skeleton>,
        commands: Receiver<StageCommand>,
        clock: Arc<Clock>,
        times: Arc<FrameTimes>,
        heads: Arc<Heads>,
    ) -> Stage {
        let joints = skeleton.len();
        Stage {
            points: Vec::new(),
            heads,
            look: LookAt::new(&skeleton),
            head_joints: head_joints(&skeleton),
            skeleton: Arc::clone(&skeleton),
            fps,
            time_scale,
            bap: bap::Encoder::new(&skeleton),
            engine: Engine::new(skeleton),
            agents: Vec::new(),
            sinks: HashMap::new(),
            commands,
            clock,
            times,
            frame: 0,
            local: vec![Quat::IDENTITY; joints],
            world: vec![Vec3::ZERO; joints],
            text: String::with_capacity(4096),
            audio: Vec::with_capacity(AUDIO_BYTES),
            gone: Vec::new(),
        }
    }

    fn dt(&self) -> f64 {
        1.0 / f64::from(self.fps)
    }

    /// Runs frames at the configured rate until `stop` is set.
    pub(crate) fn run(mut self, stop: &AtomicBool) {
        raise_priority(FRAME_NICE);
        let wall_dt = Duration::from_secs_f64(self.dt() / self.time_scale);
        let paced = self.time_scale.is_finite();
        let mut origin = Instant::now();
        let mut ticks: u32 = 0;
        let mut last = None;
        while !stop.load(Ordering::Relaxed) {
            let (start, cpu) = (Instant::now(), thread_cpu());
            self.tick();
            let work = start.elapsed();
            let cpu = cpu.zip(thread_cpu()).map_or(0, |(a, b)| micros(b - a));
            let interval = last.map_or(0, |l: Instant| micros(start - l));
            self.times
                .record(self.frame - 1, interval, micros(work), cpu);
            last = Some(start);
            if paced {
                ticks += 1;
                let deadline = origin + wall_dt * ticks;
                let now = Instant::now();
                if now > deadline + MAX_LAG {
                    (origin, ticks) = (now, 0);
                } else if deadline > now {
                    std::thread::sleep(deadline - now);
                }
            }
        }
    }

    /// One frame.
    pub(crate) fn tick(&mut self) {
        let now = self.frame as f64 * self.dt();
        for _ in 0..MAX_COMMANDS_PER_FRAME {
            match self.commands.try_recv() {
                Ok(command) => self.apply(command, now),
                Err(_) => break,
            }
        }
        self.install_due(now);
        self.move_heads();
        self.send_frames(now);
        self.send_audio(now);
        for client in self.gone.drain(..) {
            self.sinks.remove(&client);
            for a in &mut self.agents {
                a.subscribers.retain(|s| s.0 != client);
                a.listeners.retain(|&l| l != client);
            }
        }
        // `dt` is 1 / fps of a checked config; the engine has no output to size.
        let _ = self.engine.step(self.dt() as f32);
        self.clock.publish(self.frame);
        self.frame += 1;
    }

    fn apply(&mut self, command: StageCommand, now: f64) {
        match command {
            StageCommand::Agent {
                agent,
                clip,
                placement,
                head,
            } => {
                if self.points.len() <= head {
                    self.points.resize(head + 1, Vec3::ZERO);
                }
                let fresh = Agent {
                    epoch: now,
                    waiting: None,
                    subscribers: Vec::new(),
                    listeners: Vec::new(),
                    voice: SpeechTrack::default(),
                    placement,
                    head,
                    tracks: Vec::new(),
                };
                if agent == self.engine.agents() {
                    self.engine.add_agent(clip);
                    self.agents.push(fresh);
                } else if agent < self.agents.len() {
                    self.engine.set_clip(agent, clip);
                    // Time 0 is finite: the seek cannot fail.
                    let _ = self.engine.seek(agent, 0.0);
                    self.agents[agent] = fresh;
                }
            }
            StageCommand::Install {
                agent,
                clip,
                epoch,
                tracks,
            } => {
                if let Some(a) = self.agents.get_mut(agent) {
                    a.waiting = Some((clip, epoch, tracks));
                }
            }
            StageCommand::Speak { agent, spoken } => {
                if let Some(a) = self.agents.get_mut(agent) {
                    a.voice.add(spoken);
                }
            }
            StageCommand::Cut { agent, block, at } => {
                if let Some(a) = self.agents.get_mut(agent) {
                    a.voice.cut(&block, at);
                }
            }
            StageCommand::Point { slot, point } => {
                if self.points.len() <= slot {
                    self.points.resize(slot + 1, Vec3::ZERO);
                }
                self.points[slot] = point;
            }
            StageCommand::Frames { client, frames } => {
                self.sinks.insert(client, frames);
            }
            StageCommand::Subscribe {
                agent,
                client,
                format,
                audio,
            } => {
                if let Some(a) = self.agents.get_mut(agent) {
                    a.subscribers.retain(|s| s.0 != client);
                    if format != FrameFormat::None {
                        a.subscribers.push((client, format));
                    }
                    a.listeners.retain(|&l| l != client);
                    if audio {
                        a.listeners.push(client);
                    }
                }
            }
            StageCommand::Release { agent } => {
                if let Some(a) = self.agents.get_mut(agent) {
                    a.subscribers.clear();
                    a.listeners.clear();
                    a.voice = SpeechTrack::default();
                }
            }
            StageCommand::Forget { client } => self.gone.push(client),
        }
    }

    /// Installs each waiting clip whose start has come; one that arrived late plays from
    /// where it has got to.
    fn install_due(&mut self, now: f64) {
        let half_frame = 0.5 * self.dt();
        for (agent, a) in self.agents.iter_mut().enumerate() {
            let due = a.waiting.as_ref().is_some_and(|w| w.1 <= now + half_frame);
            if let Some((clip, epoch, tracks)) = a.waiting.take_if(|_| due) {
                a.epoch = epoch;
                // Targets only the clip knew of (the built-in `user`, `camera`) do not move.
                a.tracks = tracks;
                self.engine.set_clip(agent, clip);
                // The time is finite: both are frame times of a checked fps.
                let _ = self.engine.seek(agent, ((now - epoch) as f32).max(0.0));
            }
        }
    }

    /// Puts each agent's head slot where its head is (the last frame's pose).
    fn move_heads(&mut self) {
        for (agent, a) in self.agents.iter().enumerate() {
            let [l, r] = self
                .head_joints
                .map(|j| self.engine.world_position(agent, j));
            let p = a.placement.to_world((l + r) / 2.0);
            self.points[a.head] = p;
            self.heads.set(agent, p);
        }
    }

    /// Turns the pose in `local` (with its root at `root`) toward where the targets of
    /// `agent`'s clip are now, at global time `now`.
    fn follow_targets(&mut self, agent: AgentId, now: f64, root: Vec3) {
        let a = &self.agents[agent];
        let Some(look) = &mut self.look else { return };
        let t = (now - a.epoch) as f32;
        for (track, slot) in &a.tracks {
            let w = track.weight(t);
            if w > 0.0 {
                let target = a.placement.to_local(self.points[*slot]);
                look.apply(&self.skeleton, &mut self.local, root, track, target, w);
            }
        }
    }

    fn send_frames(&mut self, now: f64) {
        for agent in 0..self.agents.len() {
            if self.agents[agent].subscribers.is_empty() {
                continue;
            }
            self.engine
                .read_pose(agent, &mut self.local, &mut self.world);
            self.follow_targets(agent, now, self.world[0]);
            let a = &self.agents[agent];
            // Frames are in the world: the body where the scene places it.
            self.world[0] = a.placement.to_world(self.world[0]);
            self.local[0] = a.placement.rotation() * self.local[0];
            for &(client, format) in &a.subscribers {
                let Some(sink) = self.sinks.get(&client) else {
                    continue;
                };
                let Some(mut buf) = sink.free_buffer() else {
                    continue; // the client is behind: this frame is dropped for it
                };
                match format {
                    FrameFormat::Binary => {
                        protocol::begin(&mut buf, protocol::TYPE_BINARY);
                        let header = FrameHeader {
                            handle: agent as u32,
                            frame: self.frame as u32,
                            time: now as f32,
                            joints: self.local.len() as u32,
                        };
                        buf.extend_from_slice(bytemuck::bytes_of(&header));
                        buf.extend_from_slice(bytemuck::cast_slice(&self.local));
                        buf.extend_from_slice(bytemuck::bytes_of(&self.world[0]));
                    }
                    _ => {
                        protocol::begin(&mut buf, protocol::TYPE_BAP);
                        self.text.clear();
                        use std::fmt::Write as _;
                        let _ = writeln!(self.text, "{agent} {} {now}", self.frame);
                        self.text.push_str(self.bap.mask());
                        self.text.push('\n');
                        let frame = self.frame;
                        self.bap
                            .values(frame, &self.local, self.world[0], &mut self.text);
                        self.text.push('\n');
                        buf.extend_from_slice(self.text.as_bytes());
                    }
                }
                protocol::finish(&mut buf);
                if !sink.send(buf) {
                    self.gone.push(client);
                }
            }
        }
    }

    /// This frame's speech audio, to each agent's listeners (dropped for a client that is
    /// behind, like its frames).
    fn send_audio(&mut self, now: f64) {
        // The frame ends where the next begins, to the bit (a speech starting there
        // sounds in the next frame only).
        let (frame, t1) = (self.frame as u32, (self.frame + 1) as f64 * self.dt());
        for (agent, a) in self.agents.iter_mut().enumerate() {
            if a.listeners.is_empty() || a.voice.is_silent_after(now) {
                continue;
            }
            if !a.voice.chunk(agent as u32, frame, now, t1, &mut self.audio) {
                continue;
            }
            for &client in &a.listeners {
                let Some(sink) = self.sinks.get(&client) else {
                    continue;
                };
                let Some(mut buf) = sink.free_buffer() else {
                    continue;
                };
                buf.clear();
                buf.extend_from_slice(&self.audio);
                if !sink.send(buf) {
                    self.gone.push(client);
                }
            }
        }
    }
}

/// The joints whose midpoint is a character's head as a target: the eyes, or the skull
/// base (the root for a body without one).
fn head_joints(skel: &Skeleton) -> [JointId; 2] {
    match (skel.joint("l_eyeball_joint"), skel.joint("r_eyeball_joint")) {
        (Some(l), Some(r)) => [l, r],
        _ => [skel.joint("skullbase").unwrap_or(0); 2],
    }
}

/// Bytes of the largest frame message of `skeleton` (a BAP text frame's values take at
/// most 12 bytes each), for charging frame pools.
pub(crate) fn frame_bytes(skeleton: &Skeleton) -> usize {
    let binary =
        protocol::PREFIX + 1 + std::mem::size_of::<FrameHeader>() + skeleton.len() * 16 + 12;
    let bap = protocol::PREFIX + 1 + 64 + 2 * bap::BAP_COUNT + 12 * (bap::BAP_COUNT + 1);
    binary.max(bap)
}
