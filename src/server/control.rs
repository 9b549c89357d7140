//! The control thread: owns every client's message queue and every character (its BML
//! [`Realizer`], its audience, its queued blocks), and does all the work a request
//! asks for off the frame thread: scheduling blocks, answering, reporting progress as
//! the frame thread's clock passes sync points, handing planning jobs to the clip
//! builder and built clips to the frame thread. It enforces the limits
//! ([`super::limits`]), closes idle clients, releases idle characters, and on shutdown
//! ends every running block with its `:end`.
//!
//! A document is scheduled a few blocks at a time, with progress reported and other
//! clients' requests handled between, so a 1 000-block document delays only its own
//! client's later requests (which keep their order behind it).

use std::collections::{HashMap, VecDeque};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, TrySendError};
use std::sync::Arc;
use std::time::{Duration, Instant};

use serde_json::json;

use super::admission::Admission;
use super::audio;
use super::clip_builder::{self, Built, Job};
use super::connection::{audio_bytes, ClientId, Frames, Outbox};
use super::limits::{self, Budget, Charge, Limits};
use super::protocol::{self, FeedbackFormat, Request};
use super::stage::{Clock, FrameTimes, Heads, StageCommand};
use super::targets::LiveScene;
use super::ServerConfig;
use crate::bml::{
    self, BehaviourKind, BlockStatus, Feedback, FeedbackKind, Id, Realizer, SourcePos, VoicedBlock,
    WarningType,
};
use crate::body::Pose;
use crate::engine::{AgentId, Clip};
use crate::expressivity::Ease;
use crate::realize::{AssetTiming, Assets};

/// Longest character name, bytes.
pub const MAX_CHARACTER_NAME: usize = 128;
/// Character of blocks that name none.
pub const DEFAULT_CHARACTER: &str = "default";
/// Blocks of a document scheduled between two looks at the clock and the queue.
const BLOCKS_PER_STEP: usize = 32;
/// Events taken from the queue between two steps of documents.
const EVENTS_PER_STEP: usize = 64;
/// Events held back behind their clients' documents, at most; past it the queue waits.
const MAX_HELD: usize = 4096;
/// Finished blocks a character keeps (sync references to them stay answerable).
const KEEP_FINISHED: usize = 16;
/// How often idle clients and characters are looked for.
const HOUSEKEEPING: Duration = Duration::from_millis(250);
/// The fewest frames between a change's arrival and its effect (see [`Control::lead`]).
const MIN_LEAD_FRAMES: u64 = 2;
/// The most simulated seconds between a change's arrival and its effect.
const MAX_LEAD: f64 = 2.0;
/// Wall seconds a clip is expected to take to plan before any has been timed.
const FIRST_BUILD: f64 = 0.02;

/// What reaches the control thread: from connections, and from the clip builder.
pub(crate) enum Event {
    Connect {
        client: ClientId,
        outbox: Outbox,
        frames: Frames,
    },
    Request {
        client: ClientId,
        request: Request,
    },
    /// A parsed `bml` request, `bytes` long, with its blocks' speech spoken, charged to
    /// the budget until scheduled.
    Bml {
        client: ClientId,
        character: Option<String>,
        doc: bml::Document,
        voiced: Vec<VoicedBlock>,
        bytes: usize,
        charge: Charge,
    },
    /// Feedback for this client only (its malformed message).
    Warn {
        client: ClientId,
        feedback: Feedback,
    },
    Disconnect {
        client: ClientId,
    },
    Built(Built),
}

impl Event {
    /// The client an event comes from (none: the clip builder's).
    fn client(&self) -> Option<ClientId> {
        match self {
            Event::Connect { client, .. }
            | Event::Request { client, .. }
            | Event::Bml { client, .. }
            | Event::Warn { client, .. }
            | Event::Disconnect { client } => Some(*client),
            Event::Built(_) => None,
        }
    }
}

struct Client {
    outbox: Outbox,
    format: FeedbackFormat,
    /// It sent `hello` (with the token, where the server has one).
    hello: bool,
    connected: Instant,
    last_request: Instant,
    /// Its blocks not yet ended.
    queued: usize,
    /// Characters it is in the audience of, and those it subscribed to.
    characters: usize,
    subscriptions: usize,
}

/// A scheduled block, charged to the budget until its realizer forgets it.
struct Queued {
    id: Id,
    client: ClientId,
    start: f64,
    ended: bool,
    _charge: Charge,
}

struct Character {
    name: String,
    agent: AgentId,
    realizer: Realizer<AssetTiming>,
    /// The newest clip sent to the frame thread and the global time it starts at (it
    /// may lie ahead: the clip then waits there).
    playing: (Arc<Clip>, f64),
    /// The schedule changed since the clip was built.
    dirty: bool,
    /// A clip is being built, since then.
    building: Option<Instant>,
    /// Changes to the schedule so far, and the last one the frames show, from frame
    /// `shown_from` on: progress is reported only while they agree, so feedback never
    /// runs ahead of the motion it reports, however late a clip is planned.
    changes: u64,
    shown: u64,
    shown_from: u64,
    /// Where the planned window ends (infinite: it reaches the end of the schedule).
    until: f64,
    /// Where the last job's window ended, and blocks submitted since that job.
    seen_until: f64,
    fresh: Vec<Id>,
    blocks: Vec<Queued>,
    /// Clients that receive this character's feedback, and those subscribed to it (with
    /// frames or without).
    audience: Vec<ClientId>,
    subscribers: Vec<ClientId>,
    /// Clients that asked for its speech audio and mouth tracks.
    listeners: Vec<ClientId>,
    /// Since when it has had no client, subscription or block.
    idle_since: Option<Instant>,
    /// Its head's slot in the scene.
    head: usize,
    /// Where the newest clip looks at named targets.
    tracking: Vec<crate::targeting::Tracking>,
    /// Shift behaviours ending up to this time were handed to the clip builder.
    settled_until: f64,
    _charge: Charge,
}

impl Character {
    fn unended(&self) -> usize {
        self.blocks.iter().filter(|b| !b.ended).count()
    }

    /// The schedule changed: a clip must be planned, and progress waits for it.
    fn changed(&mut self) {
        self.dirty = true;
        self.changes += 1;
    }

    /// Whether the frames sent by `frame` show every change to the schedule.
    fn shows_schedule(&self, frame: u64) -> bool {
        self.shown == self.changes && frame >= self.shown_from
    }
}

/// A document being scheduled a few blocks at a time.
struct Pending {
    client: ClientId,
    character: Option<String>,
    blocks: std::vec::IntoIter<(bml::Block, VoicedBlock)>,
    /// Bytes of BML per block, for charging.
    share: usize,
    now: f64,
    _charge: Charge,
}

/// The control thread's channels and shared state.
pub(crate) struct Links {
    pub events: Receiver<Event>,
    pub stage: SyncSender<StageCommand>,
    pub jobs: SyncSender<Job>,
    pub clock: Arc<Clock>,
    pub times: Arc<FrameTimes>,
    pub heads: Arc<Heads>,
    pub budget: Arc<Budget>,
    pub admission: Arc<Admission>,
    pub token: bool,
}

/// The control thread's state.
pub(crate) struct Control {
    cfg: ServerConfig,
    limits: Limits,
    assets: Assets,
    timing: AssetTiming,
    rest: Arc<Clip>,
    bap_mask: String,
    key_bytes: usize,
    links: Links,
    characters: Vec<Option<Character>>,
    free_agents: Vec<AgentId>,
    by_name: HashMap<String, AgentId>,
    clients: HashMap<ClientId, Client>,
    /// Documents being scheduled, taking turns a step each.
    pending: VecDeque<Pending>,
    /// Events of clients with a document being scheduled, in order, to be handled after it.
    held: VecDeque<Event>,
    /// The frame whose time progress was last reported up to.
    reported: Option<u64>,
    /// The clip builder's recent wall time per clip, seconds (the longest lately).
    build_wall: f64,
    /// Named targets: objects, and each character's head.
    scene: LiveScene,
    progress: Vec<Feedback>,
    gone: Vec<ClientId>,
}

impl Control {
    pub(crate) fn new(cfg: ServerConfig, assets: Assets, links: Links) -> Control {
        let scene = assets.scene.clone();
        let rest = Pose::rest(&assets.skeleton);
        let rest = Clip::new(rest.local.len(), &[(0.0, &rest, Ease::Linear)])
            .expect("the rest pose is a valid clip");
        let bap_mask = crate::export::bap::Encoder::new(&assets.skeleton)
            .mask()
            .to_owned();
        Control {
            limits: cfg.limits.clone(),
            cfg,
            timing: AssetTiming::new(Arc::new(assets.clone())),
            key_bytes: assets.skeleton.len() * 24 + 64,
            assets,
            rest: Arc::new(rest),
            bap_mask,
            links,
            characters: Vec::new(),
            free_agents: Vec::new(),
            by_name: HashMap::new(),
            clients: HashMap::new(),
            pending: VecDeque::new(),
            held: VecDeque::new(),
            reported: None,
            build_wall: FIRST_BUILD,
            scene: LiveScene::new(&scene),
            progress: Vec::with_capacity(256),
            gone: Vec::new(),
        }
    }

    fn dt(&self) -> f64 {
        1.0 / f64::from(self.cfg.fps)
    }

    /// Global time of the last frame sent.
    fn now(&self) -> f64 {
        self.links.clock.frame() as f64 * self.dt()
    }

    /// Frames between a change's arrival (a block, an interrupt) and its effect: twice
    /// the clip builder's recent time to plan, in simulated time, so that the clip
    /// showing it is installed before it is due and the body neither waits nor skips;
    /// at least [`MIN_LEAD_FRAMES`], at most [`MAX_LEAD`].
    fn lead(&self) -> u64 {
        let dt = self.dt();
        let planned = 2.0 * self.build_wall * self.cfg.time_scale;
        let max = (MAX_LEAD / dt).ceil() as u64;
        ((planned.min(MAX_LEAD) / dt).ceil() as u64).clamp(MIN_LEAD_FRAMES, max)
    }

    /// Global time at which a change arriving now takes effect.
    fn effective(&self) -> f64 {
        (self.links.clock.frame() + self.lead()) as f64 * self.dt()
    }

    /// Handles events until `stop`, then ends every running block and closes every
    /// client.
    pub(crate) fn run(mut self, stop: &AtomicBool) {
        super::stage::raise_priority(super::stage::PLANNING_NICE);
        let wall_dt = Duration::from_secs_f64(self.dt() / self.cfg.time_scale)
            .clamp(Duration::from_millis(1), Duration::from_millis(100));
        let mut housekeeping = Instant::now();
        while !stop.load(Ordering::Relaxed) {
            if self.pending.is_empty() {
                match self.links.events.recv_timeout(wall_dt) {
                    Ok(event) => self.take(event),
                    Err(RecvTimeoutError::Timeout) => {}
                    Err(RecvTimeoutError::Disconnected) => break,
                }
            } else {
                self.step_document();
                for _ in 0..EVENTS_PER_STEP {
                    if self.held.len() >= MAX_HELD {
                        break;
                    }
                    match self.links.events.try_recv() {
                        Ok(event) => self.take(event),
                        Err(_) => break,
                    }
                }
            }
            self.on_frame();
            if housekeeping.elapsed() >= HOUSEKEEPING {
                housekeeping = Instant::now();
                self.housekeeping(housekeeping);
            }
            self.drop_gone_clients();
        }
        self.finish();
    }

    /// Handles an event now, or holds it behind its client's document.
    fn take(&mut self, event: Event) {
        match event.client() {
            Some(c) if self.pending.iter().any(|p| p.client == c) => self.held.push_back(event),
            _ => self.handle(event),
        }
    }

    /// Schedules the next few blocks of the first document waiting; a finished document
    /// lets its client's held events through, up to its next document.
    fn step_document(&mut self) {
        let Some(mut p) = self.pending.pop_front() else {
            return;
        };
        let step: Vec<_> = p.blocks.by_ref().take(BLOCKS_PER_STEP).collect();
        let done = step.len() < BLOCKS_PER_STEP;
        let mut touched = Vec::new();
        for (block, voiced) in step {
            let character = p.character.as_deref();
            touched.extend(self.submit(p.client, character, block, voiced, p.share, p.now));
        }
        // What has started already (a MERGE block starts now) is told at once.
        touched.dedup();
        for agent in touched {
            self.progress_of(agent, self.now());
        }
        if !done {
            self.pending.push_back(p);
            return;
        }
        let client = p.client;
        drop(p);
        while let Some(i) = self.held.iter().position(|e| e.client() == Some(client)) {
            let event = self.held.remove(i).expect("a held event");
            let document = matches!(event, Event::Bml { .. });
            self.handle(event);
            if document {
                break;
            }
        }
    }

    /// Progress and planning, once per frame the frame thread has sent.
    fn on_frame(&mut self) {
        let frame = self.links.clock.frame();
        if self.reported == Some(frame) {
            return;
        }
        self.reported = Some(frame);
        let now = self.now();
        self.report_progress(now);
        self.dispatch_builds(now);
    }

    fn handle(&mut self, event: Event) {
        let now = self.now();
        match event {
            Event::Connect {
                client,
                outbox,
                frames,
            } => {
                let welcome = json!({
                    "kind": "welcome", "version": 1, "client": client,
                    "fps": self.cfg.fps, "timeScale": self.cfg.time_scale,
                    "maxMessage": protocol::MAX_MESSAGE_BYTES,
                    "frameQueue": self.limits.frame_queue, "token": self.links.token,
                });
                let at = Instant::now();
                self.clients.insert(
                    client,
                    Client {
                        outbox,
                        format: FeedbackFormat::Xml,
                        hello: false,
                        connected: at,
                        last_request: at,
                        queued: 0,
                        characters: 0,
                        subscriptions: 0,
                    },
                );
                let _ = self
                    .links
                    .stage
                    .send(StageCommand::Frames { client, frames });
                self.info(client, &welcome);
            }
            Event::Disconnect { client } => self.gone.push(client),
            Event::Warn { client, feedback } => self.feedback_to(client, &feedback),
            Event::Bml {
                client,
                character,
                doc,
                voiced,
                bytes,
                charge,
            } => {
                let now = self.effective();
                self.touch(client);
                for w in &doc.warnings {
                    self.feedback_to(client, w);
                }
                let share = bytes / doc.blocks.len().max(1);
                self.pending.push_back(Pending {
                    client,
                    character,
                    blocks: doc
                        .blocks
                        .into_iter()
                        .zip(voiced)
                        .collect::<Vec<_>>()
                        .into_iter(),
                    share,
                    now,
                    _charge: charge,
                });
            }
            Event::Request { client, request } => {
                self.touch(client);
                self.request(client, request, now);
            }
            Event::Built(built) => self.install(built),
        }
    }

    fn touch(&mut self, client: ClientId) {
        if let Some(c) = self.clients.get_mut(&client) {
            c.last_request = Instant::now();
        }
    }

    fn request(&mut self, client: ClientId, request: Request, now: f64) {
        match request {
            Request::Hello { feedback, .. } => {
                if let Some(c) = self.clients.get_mut(&client) {
                    c.format = feedback;
                    c.hello = true;
                }
            }
            Request::Bml { .. } => {} // parsed by the reader into Event::Bml
            Request::Subscribe {
                character,
                frames,
                audio,
            } => {
                let Some(agent) = self.character(client, &character) else {
                    return;
                };
                let ch = self.characters[agent].as_mut().expect("a live character");
                if !ch.subscribers.contains(&client) {
                    ch.subscribers.push(client);
                    if let Some(c) = self.clients.get_mut(&client) {
                        c.subscriptions += 1;
                    }
                }
                ch.listeners.retain(|&l| l != client);
                if audio {
                    ch.listeners.push(client);
                }
                let skel = &self.assets.skeleton;
                let info = json!({
                    "kind": "subscribed", "character": character, "handle": agent,
                    "frames": format!("{frames:?}").to_lowercase(), "fps": self.cfg.fps,
                    "joints": skel.names, "bapMask": self.bap_mask, "audio": audio,
                });
                // The info is queued before the first frame can be.
                self.info(client, &info);
                let command = StageCommand::Subscribe {
                    agent,
                    client,
                    format: frames,
                    audio,
                };
                let _ = self.links.stage.send(command);
            }
            Request::Interrupt { block, character } => {
                let name = character.as_deref().unwrap_or(DEFAULT_CHARACTER);
                let at = self.effective();
                let stopped = match self.by_name.get(name) {
                    Some(&agent) => self.interrupt(agent, &block, at),
                    None => false,
                };
                if !stopped {
                    let text = format!("no block '{block}' of character '{name}' plays now");
                    self.warn(client, WarningType::NoSuchTarget, &block, &text);
                }
            }
            Request::Target { name, position } => match self.scene.set_object(&name, position) {
                Ok(slot) => {
                    let point = self.scene.point(slot);
                    let _ = self.links.stage.send(StageCommand::Point { slot, point });
                }
                Err(text) => {
                    let id: String = name.chars().take(32).collect();
                    self.warn(client, WarningType::ParsingFailure, &id, &text);
                }
            },
            Request::Ping { token } => {
                let frame = self.links.clock.frame();
                let pong = json!({"kind": "pong", "token": token, "time": now, "frame": frame});
                self.info(client, &pong);
            }
            Request::Stats { since } => {
                let stats = self.stats(since);
                self.info(client, &stats);
            }
        }
    }

    /// Stops block `id` of the character on `agent` at `now`; false if no such block
    /// plays (one that plays but ends before `now` ends by itself).
    fn interrupt(&mut self, agent: AgentId, id: &str, now: f64) -> bool {
        let playing = self.now();
        let Some(ch) = self.characters[agent].as_mut() else {
            return false;
        };
        let Some(stopped) = ch.realizer.interrupt(id, now) else {
            return ch.realizer.blocks().any(|b| {
                b.id == id && b.status == BlockStatus::Ok && b.start <= playing && b.end > playing
            });
        };
        ch.changed();
        let unstarted = mark_unstarted(ch, &stopped.block, now);
        self.ended(unstarted);
        let cut = StageCommand::Cut {
            agent,
            block: stopped.block,
            at: stopped.at,
        };
        let _ = self.links.stage.send(cut);
        true
    }

    /// Clients whose blocks ended without reaching `:end`: one block each.
    fn ended(&mut self, clients: impl IntoIterator<Item = ClientId>) {
        for client in clients {
            if let Some(c) = self.clients.get_mut(&client) {
                c.queued = c.queued.saturating_sub(1);
            }
        }
    }

    /// Schedules one block of a document on its character, within the limits; returns
    /// the character's agent if the block was scheduled.
    fn submit(
        &mut self,
        client: ClientId,
        character: Option<&str>,
        mut block: bml::Block,
        voiced: VoicedBlock,
        share: usize,
        now: f64,
    ) -> Option<AgentId> {
        let name = character
            .map(Id::from)
            .or_else(|| block.character.clone())
            .unwrap_or_else(|| DEFAULT_CHARACTER.into());
        let agent = self.character(client, &name)?;
        let arms = block
            .behaviours
            .iter()
            .filter(|b| {
                matches!(
                    b.kind,
                    BehaviourKind::Gesture(_) | BehaviourKind::Pointing(_)
                )
            })
            .count()
            .min(2);
        let record = limits::BLOCK_BASE
            + limits::BLOCK_PER_BYTE * share
            + limits::KEYS_PER_BEHAVIOUR * block.behaviours.len() * self.key_bytes
            + audio_bytes(&voiced);
        let refusal = {
            let ch = self.characters[agent].as_ref().expect("a live character");
            let queued = self.clients.get(&client).map_or(0, |c| c.queued);
            if ch.unended() >= self.limits.blocks_per_character {
                Some(format!(
                    "character '{name}' has {} blocks queued (blocks_per_character); block refused",
                    self.limits.blocks_per_character
                ))
            } else if queued >= self.limits.blocks_per_client {
                Some(format!(
                    "this client has {} blocks queued (blocks_per_client); block refused",
                    self.limits.blocks_per_client
                ))
            } else {
                None
            }
        };
        let charge = match refusal {
            Some(text) => Err(text),
            None => self
                .links
                .budget
                .charge(record)
                .ok_or_else(|| budget_full(&self.links.budget, "block")),
        };
        let charge = match charge {
            Ok(charge) => charge,
            Err(text) => {
                let id = block.id.clone();
                let fb = Feedback::warning(WarningType::ImpossibleToSchedule, id, text, block.pos)
                    .for_character(Some(&name));
                self.feedback_to(client, &fb);
                return None;
            }
        };
        block.character = Some(name.clone());
        self.assets.apply_baseline(&mut block);
        let ch = self.characters[agent].as_mut().expect("a live character");
        let submitted = ch.realizer.submit_voiced(&block, now, voiced);
        ch.changed();
        let mut unstarted = Vec::new();
        for stopped in &submitted.interrupted {
            unstarted.extend(mark_unstarted(ch, &stopped.block, now));
            let cut = StageCommand::Cut {
                agent,
                block: stopped.block.clone(),
                at: stopped.at,
            };
            let _ = self.links.stage.send(cut);
        }
        forget(ch, &submitted.forgotten);
        if submitted.block.status == BlockStatus::Ok {
            // The clip's share of the block: its wrist paths' keys, for each arm it moves.
            let span = (submitted.block.end - submitted.block.start).min(clip_builder::WINDOW);
            let rate = f64::from(self.assets.expressivity.path_keys_per_second);
            let path_keys = arms as f64 * rate * span;
            let path_bytes = path_keys.max(0.0) as usize * self.key_bytes;
            ch.fresh.push(block.id.clone());
            ch.blocks.push(Queued {
                id: block.id.clone(),
                client,
                start: submitted.block.start,
                ended: false,
                _charge: charge.merge(self.links.budget.charge_past_cap(path_bytes)),
            });
            if let Some(c) = self.clients.get_mut(&client) {
                c.queued += 1;
            }
        }
        self.ended(unstarted);
        for fb in &submitted.feedback {
            self.feedback_to_audience(agent, fb);
        }
        if submitted.block.status == BlockStatus::Ok {
            self.speak(agent, &block.id);
        }
        Some(agent)
    }

    /// Hands block `block`'s speech audio to the frame thread, and its mouth tracks to the
    /// character's listeners.
    fn speak(&mut self, agent: AgentId, block: &str) {
        let ch = self.characters[agent].as_ref().expect("a live character");
        let spoken = audio::spoken(ch.realizer.behaviours(), block);
        if spoken.is_empty() {
            return;
        }
        let visemes = json!({
            "kind": "visemes", "character": ch.name, "block": block,
            "visemes": audio::visemes(ch.realizer.behaviours(), block),
        });
        let _ = self.links.stage.send(StageCommand::Speak { agent, spoken });
        for client in ch.listeners.clone() {
            self.info(client, &visemes);
        }
    }

    /// The character named `name`, created on first use, with `client` in its audience;
    /// `None` (the client warned) if the name or a limit refuses it.
    fn character(&mut self, client: ClientId, name: &str) -> Option<AgentId> {
        let existing = self.by_name.get(name).copied();
        let joined = existing
            .and_then(|a| self.characters[a].as_ref())
            .is_some_and(|ch| ch.audience.contains(&client));
        if !joined && self.clients.get(&client)?.characters >= self.limits.characters_per_client {
            let text = format!(
                "this client drives {} characters (characters_per_client); '{name}' refused",
                self.limits.characters_per_client
            );
            let id: String = name.chars().take(32).collect();
            self.warn(client, WarningType::CannotCreateBehavior, &id, &text);
            return None;
        }
        let agent = match existing {
            Some(agent) => agent,
            None => self.create(client, name)?,
        };
        if !joined {
            let ch = self.characters[agent].as_mut().expect("a live character");
            ch.audience.push(client);
            ch.idle_since = None;
            if let Some(c) = self.clients.get_mut(&client) {
                c.characters += 1;
            }
        }
        Some(agent)
    }

    fn create(&mut self, client: ClientId, name: &str) -> Option<AgentId> {
        let live = self.by_name.len();
        let refusal = if name.is_empty() || name.len() > MAX_CHARACTER_NAME {
            let text = format!("character names have 1..={MAX_CHARACTER_NAME} bytes");
            let id: String = name.chars().take(32).collect();
            Some((id, text))
        } else if live >= self.limits.max_characters {
            let text = format!(
                "at most {} characters (max_characters); '{name}' refused",
                self.limits.max_characters
            );
            Some((name.to_owned(), text))
        } else {
            None
        };
        let charge = match refusal {
            Some(r) => Err(r),
            None => self
                .links
                .budget
                .charge(limits::CHARACTER_BASE)
                .ok_or_else(|| {
                    (
                        name.to_owned(),
                        budget_full(&self.links.budget, "character"),
                    )
                }),
        };
        let charge = match charge {
            Ok(charge) => charge,
            Err((id, text)) => {
                self.warn(client, WarningType::CannotCreateBehavior, &id, &text);
                return None;
            }
        };
        let agent = self.free_agents.pop().unwrap_or(self.characters.len());
        if agent == self.characters.len() {
            self.characters.push(None);
        }
        let now = self.now();
        let head = self.scene.head(name);
        let command = StageCommand::Agent {
            agent,
            clip: Arc::clone(&self.rest),
            placement: self.scene.placement(name),
            head,
        };
        let _ = self.links.stage.send(command);
        self.characters[agent] = Some(Character {
            name: name.to_owned(),
            agent,
            realizer: Realizer::new(self.timing.clone(), self.assets.schedule.clone()),
            playing: (Arc::clone(&self.rest), now),
            dirty: false,
            building: None,
            changes: 0,
            shown: 0,
            shown_from: 0,
            until: f64::INFINITY,
            seen_until: f64::NEG_INFINITY,
            fresh: Vec::new(),
            blocks: Vec::new(),
            audience: Vec::new(),
            subscribers: Vec::new(),
            listeners: Vec::new(),
            idle_since: None,
            head,
            tracking: Vec::new(),
            settled_until: now,
            _charge: charge,
        });
        self.by_name.insert(name.to_owned(), agent);
        Some(agent)
    }

    fn install(&mut self, built: Built) {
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
    fn dispatch_builds(&mut self, now: f64) {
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
    fn report_progress(&mut self, now: f64) {
        for agent in 0..self.characters.len() {
            self.progress_of(agent, now);
        }
    }

    /// The progress of the character on `agent` up to `now`, to its audience; blocks that
    /// ended are counted off their clients, and old finished ones forgotten.
    fn progress_of(&mut self, agent: AgentId, now: f64) {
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

    /// Closes idle clients and releases idle characters.
    fn housekeeping(&mut self, at: Instant) {
        let idle = Duration::from_secs_f64(self.limits.idle_client_s);
        let hello = Duration::from_secs_f64(self.limits.hello_timeout_s);
        let mut closing = Vec::new();
        for (&id, c) in &self.clients {
            if self.links.token && !c.hello && at - c.connected >= hello {
                closing.push((id, "no hello with the token in time"));
            } else if c.subscriptions == 0 && c.queued == 0 && at - c.last_request >= idle {
                closing.push((id, "idle: no request, subscription or block"));
            }
        }
        for (client, why) in closing {
            let text = format!("{why}; connection closed");
            self.warn(client, WarningType::ParsingFailure, "connection", &text);
            self.gone.push(client);
        }
        let release = Duration::from_secs_f64(self.limits.idle_character_s);
        for agent in 0..self.characters.len() {
            let Some(ch) = self.characters[agent].as_mut() else {
                continue;
            };
            let busy = !ch.audience.is_empty() || ch.unended() > 0 || ch.building.is_some();
            match ch.idle_since {
                _ if busy => ch.idle_since = None,
                None => ch.idle_since = Some(at),
                Some(since) if at - since >= release => self.release(agent),
                Some(_) => {}
            }
        }
    }

    /// Forgets a character: its name may be used again, its agent by another one.
    fn release(&mut self, agent: AgentId) {
        if let Some(ch) = self.characters[agent].take() {
            self.by_name.remove(&ch.name);
            self.free_agents.push(agent);
            let _ = self.links.stage.send(StageCommand::Release { agent });
        }
    }

    fn drop_gone_clients(&mut self) {
        for client in std::mem::take(&mut self.gone) {
            if self.clients.remove(&client).is_none() {
                continue;
            }
            let _ = self.links.stage.send(StageCommand::Forget { client });
            for ch in self.characters.iter_mut().flatten() {
                ch.audience.retain(|&a| a != client);
                ch.subscribers.retain(|&s| s != client);
                ch.listeners.retain(|&l| l != client);
            }
        }
    }

    /// Shutdown: documents not yet scheduled are refused, every running block ends now
    /// (its `:end` is reported), blocks not started are warned about, and every client
    /// is closed once its queue is written.
    fn finish(&mut self) {
        let now = self.now();
        for p in std::mem::take(&mut self.pending) {
            self.not_scheduled(p.client);
        }
        let held = std::mem::take(&mut self.held);
        let queued = std::iter::from_fn(|| self.links.events.try_recv().ok());
        for event in held.into_iter().chain(queued.collect::<Vec<_>>()) {
            match event {
                Event::Bml { client, .. } => self.not_scheduled(client),
                Event::Request { .. } | Event::Built(_) => {}
                event => self.handle(event),
            }
        }
        for agent in 0..self.characters.len() {
            let Some(ch) = self.characters[agent].as_mut() else {
                continue;
            };
            // No more frames: progress need not wait for them.
            (ch.shown, ch.shown_from) = (ch.changes, 0);
            let live: Vec<(Id, f64)> = ch
                .realizer
                .blocks()
                .filter(|b| b.status == BlockStatus::Ok && b.end > now)
                .map(|b| (b.id.clone(), b.start))
                .collect();
            let mut warnings = Vec::new();
            for (id, start) in live {
                ch.realizer.interrupt(&id, now);
                if start > now {
                    let text = format!("block '{id}' will not start: the server stopped");
                    let fb = Feedback::warning(
                        WarningType::ImpossibleToSchedule,
                        id,
                        text,
                        SourcePos::default(),
                    );
                    warnings.push(fb.for_character(Some(&ch.name)));
                }
            }
            for fb in &warnings {
                self.feedback_to_audience(agent, fb);
            }
        }
        self.report_progress(now);
        for (_, client) in self.clients.drain() {
            client.outbox.close();
        }
    }

    fn not_scheduled(&mut self, client: ClientId) {
        let text = "document not scheduled: the server stopped";
        self.warn(client, WarningType::ImpossibleToSchedule, "bml", text);
    }

    /// The `stats` info: the frame thread's timings since frame `since`, and the limits.
    fn stats(&self, since: Option<u64>) -> serde_json::Value {
        let times = self.links.times.since(since);
        let summary = |pick: fn(&super::stage::FrameTime) -> u32| {
            let mut v: Vec<u32> = times.iter().map(pick).collect();
            v.sort_unstable();
            let at = |q: f64| {
                let i = ((v.len() as f64 - 1.0) * q).round() as usize;
                v.get(i).map_or(0.0, |&us| f64::from(us) / 1000.0)
            };
            json!({"p50": at(0.5), "p99": at(0.99), "max": at(1.0)})
        };
        let budget = &self.links.budget;
        json!({
            "kind": "stats",
            "frame": self.links.clock.frame(),
            "frames": times.len(),
            "periodMs": 1000.0 * self.dt() / self.cfg.time_scale,
            "intervalMs": summary(|t| t.interval_us),
            "workMs": summary(|t| t.work_us),
            "cpuMs": summary(|t| t.cpu_us),
            "clients": self.links.admission.connected(),
            "maxClients": self.links.admission.max_clients(),
            "characters": self.by_name.len(),
            "maxCharacters": self.limits.max_characters,
            "memory": {"used": budget.used(), "cap": budget.cap()},
        })
    }

    fn feedback_to_audience(&mut self, agent: AgentId, fb: &Feedback) {
        let Some(ch) = self.characters[agent].as_ref() else {
            return;
        };
        for &client in &ch.audience {
            let Some(c) = self.clients.get(&client) else {
                continue;
            };
            if !c.outbox.send(encode(c.format, fb)) {
                self.gone.push(client);
            }
        }
    }

    fn feedback_to(&mut self, client: ClientId, fb: &Feedback) {
        let Some(c) = self.clients.get(&client) else {
            return;
        };
        if !c.outbox.send(encode(c.format, fb)) {
            self.gone.push(client);
        }
    }

    fn warn(&mut self, client: ClientId, ty: WarningType, id: &str, text: &str) {
        let fb = Feedback::warning(ty, id, text, SourcePos::default());
        self.feedback_to(client, &fb);
    }

    fn info(&mut self, client: ClientId, value: &serde_json::Value) {
        let Some(c) = self.clients.get(&client) else {
            return;
        };
        let payload = value.to_string();
        if !c
            .outbox
            .send(protocol::message(protocol::TYPE_INFO, payload.as_bytes()))
        {
            self.gone.push(client);
        }
    }
}

/// A feedback message in a client's encoding.
fn encode(format: FeedbackFormat, fb: &Feedback) -> Vec<u8> {
    let payload = match format {
        FeedbackFormat::Xml => bml::feedback_xml(fb).into_bytes(),
        FeedbackFormat::Json => serde_json::to_vec(fb).unwrap_or_default(),
    };
    protocol::message(protocol::TYPE_FEEDBACK, &payload)
}

/// Marks `block` ended if it was stopped before it started (it never reaches `:end`);
/// returns its client then.
fn mark_unstarted(ch: &mut Character, block: &str, now: f64) -> Option<ClientId> {
    let q = ch
        .blocks
        .iter_mut()
        .find(|q| !q.ended && q.id == block && q.start > now)?;
    q.ended = true;
    Some(q.client)
}

/// Drops the records (and charges) of blocks the realizer forgot.
fn forget(ch: &mut Character, forgotten: &[Id]) {
    if !forgotten.is_empty() {
        ch.blocks
            .retain(|q| !(q.ended && forgotten.contains(&q.id)));
    }
}

fn budget_full(budget: &Budget, what: &str) -> String {
    format!(
        "the server's memory budget ({} MiB) is full; {what} refused",
        budget.cap() >> 20
    )
}
