//! Letting clients in: the file-descriptor limit (raised at start, and what the client
//! limit is sized from), a slot and a memory charge per client, the sockets of every
//! client (closed at once when a shutdown's grace period ends), and accepting even when
//! the process is out of descriptors, so that a client that cannot be served is told why
//! instead of waiting unanswered in the backlog.

use std::collections::HashMap;
use std::fs::File;
use std::io;
use std::net::{Shutdown, TcpListener, TcpStream};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, PoisonError};

use super::limits::{Budget, Charge};

/// File descriptors kept for everything but clients: listeners, HTTP requests (at most
/// 64 at once), the standard streams, files read.
pub const RESERVED_FDS: u64 = 128;
/// File descriptors per connected client: its socket, shared by its reader and writer.
pub const FDS_PER_CLIENT: u64 = 1;

/// The process's file-descriptor limits after `raise_fd_limit`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FdLimit {
    /// The soft limit now in force.
    pub soft: u64,
    /// The hard limit.
    pub hard: u64,
}

impl FdLimit {
    /// Clients the limit leaves room for.
    pub fn clients(self) -> usize {
        let free = self.soft.saturating_sub(RESERVED_FDS) / FDS_PER_CLIENT;
        usize::try_from(free).unwrap_or(usize::MAX)
    }
}

/// Raises the soft limit on open files to the hard limit (as far as the system allows)
/// and returns the limits then in force; `None` where there are no such limits.
#[cfg(unix)]
pub(crate) fn raise_fd_limit() -> Option<FdLimit> {
    let mut lim = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: getrlimit and setrlimit only read and write the struct passed.
    unsafe {
        if libc::getrlimit(libc::RLIMIT_NOFILE, &mut lim) != 0 {
            return None;
        }
        if lim.rlim_cur < lim.rlim_max {
            let mut raised = lim;
            raised.rlim_cur = lim.rlim_max;
            // macOS refuses more than OPEN_MAX for an unlimited hard limit.
            if libc::setrlimit(libc::RLIMIT_NOFILE, &raised) != 0 {
                raised.rlim_cur = lim.rlim_cur.max(10_240.min(lim.rlim_max));
                if libc::setrlimit(libc::RLIMIT_NOFILE, &raised) != 0 {
                    raised = lim;
                }
            }
            lim = raised;
        }
    }
    // `rlim_t` is not `u64` on every unix.
    #[allow(clippy::unnecessary_cast)]
    Some(FdLimit {
        soft: lim.rlim_cur as u64,
        hard: lim.rlim_max as u64,
    })
}

/// No file-descriptor limits to raise on this platform.
#[cfg(not(unix))]
pub(crate) fn raise_fd_limit() -> Option<FdLimit> {
    None
}

/// Connected clients, their sockets, and what each may cost.
pub(crate) struct Admission {
    max_clients: usize,
    connected: AtomicUsize,
    budget: Arc<Budget>,
    /// Bytes charged per client: its queues at their limits and its fixed holdings.
    client_bytes: usize,
    sockets: Mutex<HashMap<u64, Arc<TcpStream>>>,
}

/// A connected client's place: dropping it frees the slot, the charge and the socket's
/// entry (the client's writer holds it, so it lasts as long as the client's queue).
pub(crate) struct Slot {
    admission: Arc<Admission>,
    client: u64,
    _charge: Charge,
}

impl Admission {
    /// At most `max_clients`, each charged `client_bytes` to `budget`.
    pub(crate) fn new(
        max_clients: usize,
        budget: Arc<Budget>,
        client_bytes: usize,
    ) -> Arc<Admission> {
        Arc::new(Admission {
            max_clients,
            connected: AtomicUsize::new(0),
            budget,
            client_bytes,
            sockets: Mutex::new(HashMap::new()),
        })
    }

    /// The most clients connected at once.
    pub(crate) fn max_clients(&self) -> usize {
        self.max_clients
    }

    /// Clients connected now.
    pub(crate) fn connected(&self) -> usize {
        self.connected.load(Ordering::Acquire)
    }

    /// A slot for client `client` on `socket`, or why there is none.
    pub(crate) fn admit(
        self: &Arc<Self>,
        client: u64,
        socket: &Arc<TcpStream>,
    ) -> Result<Slot, String> {
        let taken = self
            .connected
            .fetch_update(Ordering::AcqRel, Ordering::Acquire, |n| {
                (n < self.max_clients).then_some(n + 1)
            });
        if taken.is_err() {
            return Err(format!(
                "the server is full: at most {} clients",
                self.max_clients
            ));
        }
        let Some(charge) = self.budget.charge(self.client_bytes) else {
            self.connected.fetch_sub(1, Ordering::AcqRel);
            return Err(format!(
                "the server's memory budget ({} MiB) is full",
                self.budget.cap() >> 20
            ));
        };
        self.sockets().insert(client, Arc::clone(socket));
        Ok(Slot {
            admission: Arc::clone(self),
            client,
            _charge: charge,
        })
    }

    /// Shuts down every client's socket: blocked reads and writes return at once.
    pub(crate) fn close_all(&self) {
        for socket in self.sockets().values() {
            let _ = socket.shutdown(Shutdown::Both);
        }
    }

    fn sockets(&self) -> std::sync::MutexGuard<'_, HashMap<u64, Arc<TcpStream>>> {
        self.sockets.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

impl Drop for Slot {
    fn drop(&mut self) {
        self.admission.sockets().remove(&self.client);
        self.admission.connected.fetch_sub(1, Ordering::AcqRel);
    }
}

/// A descriptor kept open to be given up when the process runs out: then one pending
/// connection can still be accepted, told why it cannot be served, and closed.
pub(crate) struct Spare(Option<File>);

impl Spare {
    pub(crate) fn new() -> Spare {
        Spare(File::open(null_device()).ok())
    }

    /// Opens the spare descriptor again, once the connection [`accept`] refused with it
    /// is closed.
    pub(crate) fn restore(&mut self) {
        if self.0.is_none() {
            self.0 = File::open(null_device()).ok();
        }
    }
}

impl Default for Spare {
    fn default() -> Self {
        Spare::new()
    }
}

fn null_device() -> &'static str {
    if cfg!(windows) {
        "NUL"
    } else {
        "/dev/null"
    }
}

/// What [`accept`] got.
pub(crate) enum Accepted {
    /// A connection to serve.
    Stream(TcpStream),
    /// The process is out of file descriptors: a connection was accepted with the spare
    /// one, to be told so and closed.
    OutOfFds(TcpStream),
    /// Nothing pending (or a passing failure).
    Nothing,
}

/// Accepts one connection from a non-blocking `listener`. After [`Accepted::OutOfFds`],
/// close the stream, then [`Spare::restore`].
pub(crate) fn accept(listener: &TcpListener, spare: &mut Spare) -> Accepted {
    match listener.accept() {
        Ok((stream, _)) => Accepted::Stream(stream),
        Err(e) if out_of_fds(&e) => {
            spare.0 = None;
            match listener.accept() {
                Ok((stream, _)) => Accepted::OutOfFds(stream),
                Err(_) => Accepted::Nothing,
            }
        }
        Err(_) => Accepted::Nothing,
    }
}

fn out_of_fds(e: &io::Error) -> bool {
    #[cfg(unix)]
    {
        matches!(e.raw_os_error(), Some(libc::EMFILE | libc::ENFILE))
    }
    #[cfg(not(unix))]
    {
        let _ = e;
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::net::TcpListener;

    #[test]
    fn slots_are_counted_charged_and_given_back() {
        let budget = Budget::new(1000);
        let admission = Admission::new(2, Arc::clone(&budget), 400);
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let socket = Arc::new(TcpStream::connect(listener.local_addr().unwrap()).unwrap());
        let a = admission.admit(1, &socket).unwrap();
        let b = admission.admit(2, &socket).unwrap();
        assert!(admission
            .admit(3, &socket)
            .err()
            .unwrap()
            .contains("at most 2"));
        drop(a);
        assert_eq!((admission.connected(), budget.used()), (1, 400));
        let tight = Admission::new(10, Arc::clone(&budget), 700);
        assert!(tight
            .admit(4, &socket)
            .err()
            .unwrap()
            .contains("memory budget"));
        assert_eq!(tight.connected(), 0);
        drop(b);
        assert_eq!(budget.used(), 0);
    }

    #[test]
    fn client_room_is_what_the_descriptors_leave() {
        let lim = FdLimit {
            soft: 1024,
            hard: 4096,
        };
        assert_eq!(lim.clients(), 896);
        assert_eq!(
            FdLimit {
                soft: 100,
                hard: 100
            }
            .clients(),
            0
        );
    }
}
