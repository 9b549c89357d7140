//! The realizer server (`gestus serve`): clients stream BML blocks over TCP and receive
//! BML feedback and, if subscribed, the frames of the characters they drive, at the
//! engine's rate. The wire protocol is in the README ("Realizer server protocol") and
//! [`protocol`]. With a viewer address ([`Server::start_with_viewer`]), the same messages
//! also travel over WebSocket (`websocket`) from a page the server serves ([`http`]);
//! [`CrowdStream`] streams `gestus crowd` to that page.
//!
//! Threads: an acceptor per listener; per client a reader and a writer; the control
//! thread (`control`), which schedules blocks, answers requests and reports progress;
//! one clip builder (`clip_builder.rs`) that builds clips (targeting, gathering, IK);
//! and the frame thread (`stage`), a fixed-rate loop that owns the engine and streams
//! frames. They talk only through bounded channels, so a slow client or a heavy
//! submission never stalls a frame. What clients may make the server hold is bounded
//! ([`Limits`]); who may drive it, by an optional token ([`Token`]).

mod access;
mod admission;
mod audio;
mod clip_builder;
mod connection;
mod control;
mod crowd_stream;
pub mod http;
mod limits;
pub mod protocol;
mod stage;
mod targets;
mod timing;
mod websocket;
mod writer;

use std::io;
use std::net::{SocketAddr, TcpListener, ToSocketAddrs};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

pub use access::{Token, TokenError};
pub use admission::{FdLimit, FDS_PER_CLIENT, RESERVED_FDS};
pub use control::{DEFAULT_CHARACTER, MAX_CHARACTER_NAME};
pub use crowd_stream::{CrowdStream, CROWD_JOINTS};
pub use http::Three;
pub use limits::Limits;
pub use targets::{MAX_TARGETS, MAX_TARGET_NAME};

use crate::realize::Assets;
use admission::Admission;
use connection::Hub;
use limits::Budget;

/// Events queued from all connections (and the clip builder) to the control thread.
const EVENT_QUEUE: usize = 4096;
/// Commands queued from the control thread to the frame thread.
const STAGE_QUEUE: usize = 4096;
/// Planning jobs queued (one per character at most is in flight).
const JOB_QUEUE: usize = 64;
/// After the grace period and the sockets' closing, how long threads get to end before
/// they are left to end on their own (a clip being planned is not waited for).
const JOIN_AFTER_CLOSE: Duration = Duration::from_millis(250);

/// How the server runs.
#[derive(Debug, Clone, PartialEq)]
pub struct ServerConfig {
    /// Frames per second of the engine (and of every frame stream).
    pub fps: f32,
    /// Simulated seconds per wall-clock second: 1 is real time, more runs faster (tests),
    /// infinity as fast as possible.
    pub time_scale: f64,
    /// Worker threads of the engine's parallel passes.
    pub threads: usize,
    /// What clients may make the server hold, and its timeouts.
    pub limits: Limits,
    /// The token `hello` must present first, if any.
    pub token: Option<Token>,
}

impl Default for ServerConfig {
    fn default() -> Self {
        ServerConfig {
            fps: 25.0,
            time_scale: 1.0,
            threads: 2,
            limits: Limits::default(),
            token: None,
        }
    }
}

/// Why a server could not start.
#[derive(Debug, thiserror::Error)]
pub enum ServerError {
    /// The frame rate is outside 1..=1000.
    #[error("fps must be within 1..=1000, got {0}")]
    Fps(f32),
    /// The time scale is not positive.
    #[error("time scale must be positive, got {0}")]
    TimeScale(f64),
    /// The thread count is outside 1..=256.
    #[error("threads must be within 1..=256, got {0}")]
    Threads(usize),
    /// A limit is out of its range.
    #[error("limits: {0}")]
    Limits(String),
    /// The open-file limit leaves no descriptor for a client.
    #[error(
        "the open-file limit ({0}) leaves no room for clients: {RESERVED_FDS} are kept for the server"
    )]
    Fds(u64),
    /// A listening socket could not be opened.
    #[error("listening: {0}")]
    Io(#[from] io::Error),
    /// The viewer's page could not be built (no three.js in the folder given).
    #[error("viewer: {0}")]
    Viewer(io::Error),
}

impl ServerConfig {
    fn check(&self) -> Result<(), ServerError> {
        if !(self.fps.is_finite() && (1.0..=1000.0).contains(&self.fps)) {
            return Err(ServerError::Fps(self.fps));
        }
        if self.time_scale.is_nan() || self.time_scale <= 0.0 {
            return Err(ServerError::TimeScale(self.time_scale));
        }
        if !(1..=256).contains(&self.threads) {
            return Err(ServerError::Threads(self.threads));
        }
        self.limits
            .check()
            .map_err(|(_, why)| ServerError::Limits(why))
    }
}

/// A running server; [`Server::shutdown`] (or dropping it) stops it: running blocks
/// end, queued messages are written within the grace period, then every connection
/// closes and the threads are joined.
pub struct Server {
    addr: Option<SocketAddr>,
    http: Option<SocketAddr>,
    stop: Arc<AtomicBool>,
    threads: Vec<JoinHandle<()>>,
    admission: Arc<Admission>,
    fd_limit: Option<FdLimit>,
    grace: Duration,
}

/// A listener on `addr`, not blocking (acceptors poll their stop flag).
fn listen(addr: impl ToSocketAddrs) -> io::Result<TcpListener> {
    let listener = TcpListener::bind(addr)?;
    listener.set_nonblocking(true)?;
    Ok(listener)
}

impl Server {
    /// Listens on `addr` (port 0: the OS picks one, see [`Server::local_addr`]) and starts.
    pub fn start(
        addr: impl ToSocketAddrs,
        cfg: ServerConfig,
        assets: Assets,
    ) -> Result<Server, ServerError> {
        cfg.check()?;
        Server::launch(Some(listen(addr)?), None, cfg, assets)
    }

    /// Serves the viewer on `http` (the page at `/`, the body at `/body.glb`, the
    /// protocol over WebSocket at `/ws`, three.js from `three`) and, if `tcp` is given,
    /// the TCP protocol there; both drive the same characters.
    pub fn start_with_viewer(
        tcp: Option<&str>,
        http: &str,
        three: Three,
        cfg: ServerConfig,
        assets: Assets,
    ) -> Result<Server, ServerError> {
        cfg.check()?;
        let tcp = tcp.map(listen).transpose()?;
        let site = http::Site::new(three, &assets.skeleton).map_err(ServerError::Viewer)?;
        Server::launch(tcp, Some((listen(http)?, site)), cfg, assets)
    }

    fn launch(
        tcp: Option<TcpListener>,
        http: Option<(TcpListener, http::Site)>,
        cfg: ServerConfig,
        assets: Assets,
    ) -> Result<Server, ServerError> {
        let addr = tcp.as_ref().map(TcpListener::local_addr).transpose()?;
        let http_addr = http.as_ref().map(|(l, _)| l.local_addr()).transpose()?;
        let limits = cfg.limits.clone();
        let fd_limit = admission::raise_fd_limit();
        let max_clients = match fd_limit {
            Some(fd) if fd.clients() == 0 => return Err(ServerError::Fds(fd.soft)),
            Some(fd) => limits.max_clients.min(fd.clients()),
            None => limits.max_clients,
        };
        let budget = Budget::new(limits.memory_bytes());
        let frame_bytes = stage::frame_bytes(&assets.skeleton);
        let client_bytes = Hub::client_bytes(
            limits.frame_queue,
            frame_bytes,
            limits.message_queue_bytes(),
        );
        let admission = Admission::new(max_clients, Arc::clone(&budget), client_bytes);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(cfg.threads)
            .thread_name(|i| format!("gestus-engine-{i}"))
            .build()
            .map_err(io::Error::other)?;
        let stop = Arc::new(AtomicBool::new(false));
        let (events_tx, events) = mpsc::sync_channel(EVENT_QUEUE);
        let (stage_tx, stage_rx) = mpsc::sync_channel(STAGE_QUEUE);
        let (jobs_tx, jobs) = mpsc::sync_channel(JOB_QUEUE);
        let clock = Arc::new(timing::Clock::default());
        let times = Arc::new(timing::FrameTimes::default());
        let heads = Arc::new(stage::Heads::new(limits.max_characters));

        let stage = stage::Stage::new(
            cfg.fps,
            cfg.time_scale,
            Arc::clone(&assets.skeleton),
            stage_rx,
            Arc::clone(&clock),
            Arc::clone(&times),
            Arc::clone(&heads),
        );
        let engine_stop = Arc::clone(&stop);
        // The loop runs on a pool worker so that each frame's parallel passes use that
        // worker's own deque (see `Engine::play`).
        let engine = std::thread::Builder::new()
            .name("gestus-frames".into())
            .spawn(move || pool.install(|| stage.run(&engine_stop)))?;
        let (builder_assets, built) = (assets.clone(), events_tx.clone());
        let clip_builder = std::thread::Builder::new()
            .name("gestus-clips".into())
            .spawn(move || clip_builder::run(builder_assets, jobs, built))?;
        let links = control::Links {
            events,
            stage: stage_tx,
            jobs: jobs_tx,
            clock,
            times,
            heads,
            budget: Arc::clone(&budget),
            admission: Arc::clone(&admission),
            token: cfg.token.is_some(),
        };
        let hub = Arc::new(Hub::new(
            events_tx,
            Arc::clone(&admission),
            budget,
            cfg.token.clone(),
            assets.schedule.clone(),
            &limits,
        ));
        let control = control::Control::new(cfg, assets, links);
        let control_stop = Arc::clone(&stop);
        let control = std::thread::Builder::new()
            .name("gestus-control".into())
            .spawn(move || control.run(&control_stop))?;
        let mut threads = vec![engine, control, clip_builder];
        if let Some((listener, site)) = http {
            let hub = Arc::clone(&hub);
            let upgrade = move |stream, leftover| {
                hub.open(stream, connection::Transport::WebSocket(leftover))
            };
            let stop = Arc::clone(&stop);
            threads.push(
                std::thread::Builder::new()
                    .name("gestus-http".into())
                    .spawn(move || {
                        http::serve(listener, Arc::new(site), Arc::new(upgrade), stop)
                    })?,
            );
        }
        if let Some(listener) = tcp {
            let stop = Arc::clone(&stop);
            threads.push(
                std::thread::Builder::new()
                    .name("gestus-accept".into())
                    .spawn(move || connection::accept(listener, hub, stop))?,
            );
        }
        Ok(Server {
            addr,
            http: http_addr,
            stop,
            threads,
            admission,
            fd_limit,
            grace: Duration::from_secs_f64(limits.grace_s),
        })
    }

    /// The address of the TCP protocol, or of the viewer where the server has no TCP
    /// listener.
    pub fn local_addr(&self) -> SocketAddr {
        self.addr.or(self.http).expect("a server has a listener")
    }

    /// The viewer's HTTP address, if it serves one.
    pub fn http_addr(&self) -> Option<SocketAddr> {
        self.http
    }

    /// The most clients connected at once: the configured limit, or less where the
    /// file descriptors allow less.
    pub fn max_clients(&self) -> usize {
        self.admission.max_clients()
    }

    /// The process's file-descriptor limits as the server raised them.
    pub fn fd_limit(&self) -> Option<FdLimit> {
        self.fd_limit
    }

    /// Stops: stops accepting, ends every running block (its `:end` is sent), writes
    /// what is queued for at most the grace period, closes every connection and joins
    /// the threads (one still planning a clip then is left to end on its own).
    pub fn shutdown(mut self) {
        self.stop_and_join();
    }

    fn stop_and_join(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        let until = |deadline: Instant, threads: &[JoinHandle<()>]| {
            while Instant::now() < deadline && !threads.iter().all(JoinHandle::is_finished) {
                std::thread::sleep(Duration::from_millis(2));
            }
        };
        until(Instant::now() + self.grace, &self.threads);
        self.admission.close_all();
        until(Instant::now() + JOIN_AFTER_CLOSE, &self.threads);
        for t in self.threads.drain(..) {
            if t.is_finished() {
                let _ = t.join();
            }
        }
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        self.stop_and_join();
    }
}
