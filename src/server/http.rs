//! The viewer's HTTP side (`gestus serve --http`, `gestus crowd --http`): the page and
//! its scripts, the body as a GLB, a local three.js for offline use, and the WebSocket
//! upgrade at `/ws`, after which the connection belongs to the caller (the realizer
//! server's connections, or the crowd stream).
//!
//! One thread per request and one request per connection (`Connection: close`): a page
//! load is a handful of requests, so keep-alive would buy nothing worth its state.

use std::io::{self, Read};
use std::net::{Shutdown, TcpListener, TcpStream};
use std::path::{Component, Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use super::admission::{self, Accepted, Spare};
use super::writer;
use crate::body::Skeleton;
use crate::engine::Recording;
use crate::export::gltf;

/// Where the page loads three.js from by default: the npm release the page is written
/// against, on a CDN (`.ci/run` installs the same release for the browser test).
pub const DEFAULT_THREE_URL: &str = "https://cdn.jsdelivr.net/npm/three@0.187.0";

/// Longest request head read, bytes; a longer one is answered 431.
const MAX_HEAD: usize = 16 * 1024;
/// How long a client may take to send its request head.
const HEAD_TIMEOUT: Duration = Duration::from_secs(5);
/// How often a waiting handler looks at the stop flag.
const POLL: Duration = Duration::from_millis(100);
/// How long a response waits for the client's unread input before closing.
const LINGER: Duration = Duration::from_millis(500);
/// Requests handled at once; more are answered 503.
const MAX_REQUESTS: usize = 64;
/// Largest file served from a local three.js directory.
const MAX_FILE: u64 = 64 << 20;

/// The page and its modules, compiled into the binary.
const INDEX: &str = include_str!("../../viewer/index.html");
const FILES: [(&str, &str); 7] = [
    ("/viewer/style.css", include_str!("../../viewer/style.css")),
    ("/viewer/main.js", include_str!("../../viewer/main.js")),
    (
        "/viewer/protocol.js",
        include_str!("../../viewer/protocol.js"),
    ),
    ("/viewer/stage.js", include_str!("../../viewer/stage.js")),
    (
        "/viewer/characters.js",
        include_str!("../../viewer/characters.js"),
    ),
    ("/viewer/crowd.js", include_str!("../../viewer/crowd.js")),
    (
        "/viewer/timeline.js",
        include_str!("../../viewer/timeline.js"),
    ),
];
/// Where the import map points when three.js is served from a local directory.
const LOCAL_THREE: &str = "/three";

/// Where the page loads three.js from.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Three {
    /// A URL under which `build/three.module.js` and `examples/jsm/` lie (an npm package's
    /// root on a CDN).
    Url(String),
    /// A local copy of the npm package (`node_modules/three`), served at `/three/`.
    Dir(PathBuf),
}

impl Default for Three {
    fn default() -> Self {
        Three::Url(DEFAULT_THREE_URL.to_owned())
    }
}

/// What the viewer's HTTP side serves.
pub(crate) struct Site {
    index: String,
    three: Option<PathBuf>,
    body: Vec<u8>,
}

impl Site {
    /// The page with its import map pointing at `three`, and `skeleton`'s body in its
    /// rest pose as `/body.glb` (written by the glTF exporter, so the page shows the same
    /// body as exported files).
    pub(crate) fn new(three: Three, skeleton: &Skeleton) -> io::Result<Site> {
        let (base, dir) = match three {
            Three::Url(url) => (url.trim_end_matches('/').to_owned(), None),
            Three::Dir(dir) => {
                if !dir.join("build/three.module.js").is_file() {
                    return Err(io::Error::other(format!(
                        "{}: no build/three.module.js (expected the npm package three)",
                        dir.display()
                    )));
                }
                (LOCAL_THREE.to_owned(), Some(dir.canonicalize()?))
            }
        };
        let map = serde_json::json!({"imports": {
            "three": format!("{base}/build/three.module.js"),
            "three/addons/": format!("{base}/examples/jsm/"),
        }});
        // Inside <script>, `<` is the only character that could end the element.
        let map = map.to_string().replace('<', "\\u003c");
        let rest = Recording::from_frames(
            1.0,
            skeleton.len(),
            vec![glam::Quat::IDENTITY; skeleton.len()],
            skeleton.rest_positions(),
        )
        .map_err(io::Error::other)?;
        let mut body = Vec::new();
        gltf::write(&mut body, skeleton, &rest)?;
        Ok(Site {
            index: INDEX.replace("__IMPORT_MAP__", &map),
            three: dir,
            body,
        })
    }

    /// The response to a GET of `path` (query removed), or `None` for 404.
    fn get(&self, path: &str) -> Option<(&'static str, Vec<u8>)> {
        if path == "/" || path == "/index.html" {
            return Some(("text/html; charset=utf-8", self.index.as_bytes().to_vec()));
        }
        if path == "/body.glb" {
            return Some(("model/gltf-binary", self.body.clone()));
        }
        if let Some((name, text)) = FILES.iter().find(|(name, _)| *name == path) {
            return Some((content_type(name), text.as_bytes().to_vec()));
        }
        let rel = path.strip_prefix(LOCAL_THREE)?.strip_prefix('/')?;
        let file = local_file(self.three.as_deref()?, rel)?;
        Some((content_type(rel), file))
    }
}

/// A file under `dir` named by the URL path `rel`, if it lies inside `dir` (no `..`, no
/// symbolic link out of it) and is not too large.
fn local_file(dir: &Path, rel: &str) -> Option<Vec<u8>> {
    let rel = Path::new(rel);
    let plain = rel.components().all(|c| matches!(c, Component::Normal(_)));
    if !plain || rel.as_os_str().is_empty() {
        return None;
    }
    let path = dir.join(rel).canonicalize().ok()?;
    if !path.starts_with(dir) || std::fs::metadata(&path).ok()?.len() > MAX_FILE {
        return None;
    }
    std::fs::read(path).ok()
}

fn content_type(name: &str) -> &'static str {
    match name.rsplit('.').next() {
        Some("js" | "mjs") => "text/javascript; charset=utf-8",
        Some("css") => "text/css; charset=utf-8",
        Some("json") => "application/json",
        Some("wasm") => "application/wasm",
        Some("html") => "text/html; charset=utf-8",
        _ => "application/octet-stream",
    }
}

/// What to do with a connection that asked for the WebSocket at `/ws`: it gets the
/// upgraded stream and the bytes the client sent after its request, and returns the
/// threads it started (joined at shutdown; none if it refused, and the connection closes).
pub type Upgrade = dyn Fn(TcpStream, Vec<u8>) -> Vec<JoinHandle<()>> + Send + Sync;

/// Serves `site` and upgrades `/ws` with `upgrade` until `stop`; joins every thread
/// it started before returning.
pub(crate) fn serve(
    listener: TcpListener,
    site: Arc<Site>,
    upgrade: Arc<Upgrade>,
    stop: Arc<AtomicBool>,
) {
    let mut requests: Vec<JoinHandle<Vec<JoinHandle<()>>>> = Vec::new();
    let mut connections: Vec<JoinHandle<()>> = Vec::new();
    let mut spare = Spare::new();
    while !stop.load(Ordering::Relaxed) {
        let stream = match admission::accept(&listener, &mut spare) {
            Accepted::Stream(stream) => stream,
            Accepted::OutOfFds(stream) => {
                let _ = stream.set_nonblocking(true);
                let text = b"busy: the server is out of file descriptors\n";
                respond(&stream, 503, "text/plain", text, &[]);
                drop(stream);
                spare.restore();
                continue;
            }
            Accepted::Nothing => {
                std::thread::sleep(Duration::from_millis(5));
                continue;
            }
        };
        let (done, busy): (Vec<_>, Vec<_>) = requests.drain(..).partition(|t| t.is_finished());
        requests = busy;
        for t in done {
            connections.extend(t.join().unwrap_or_default());
        }
        connections.retain(|t| !t.is_finished());
        if requests.len() >= MAX_REQUESTS {
            let _ = stream.set_nonblocking(false);
            let text = format!("busy: at most {MAX_REQUESTS} requests at once\n");
            respond(&stream, 503, "text/plain", text.as_bytes(), &[]);
            continue;
        }
        let (site, upgrade, stop) = (Arc::clone(&site), Arc::clone(&upgrade), Arc::clone(&stop));
        let handler = std::thread::Builder::new()
            .name("gestus-http".into())
            .spawn(move || handle(stream, &site, &*upgrade, &stop));
        if let Ok(t) = handler {
            requests.push(t);
        }
    }
    for t in requests {
        connections.extend(t.join().unwrap_or_default());
    }
    for t in connections {
        let _ = t.join();
    }
}

/// Reads one request and answers it; a WebSocket request is handed to `upgrade`.
fn handle(
    mut stream: TcpStream,
    site: &Site,
    upgrade: &Upgrade,
    stop: &AtomicBool,
) -> Vec<JoinHandle<()>> {
    let setup = stream
        .set_nonblocking(false)
        .and_then(|()| stream.set_read_timeout(Some(POLL)));
    if setup.is_err() {
        return Vec::new();
    }
    let deadline = Instant::now() + HEAD_TIMEOUT;
    let mut buf = Vec::with_capacity(1024);
    let mut chunk = [0u8; 2048];
    loop {
        let mut headers = [httparse::EMPTY_HEADER; 32];
        let mut req = httparse::Request::new(&mut headers);
        match req.parse(&buf) {
            Ok(httparse::Status::Complete(head)) => {
                let rest = buf[head..].to_vec();
                return answer(stream, &req, rest, site, upgrade);
            }
            Ok(httparse::Status::Partial) if buf.len() < MAX_HEAD => {}
            Ok(httparse::Status::Partial) => {
                respond(&stream, 431, "text/plain", b"request head too large\n", &[]);
                return Vec::new();
            }
            Err(e) => {
                let text = format!("bad request: {e}\n");
                respond(&stream, 400, "text/plain", text.as_bytes(), &[]);
                return Vec::new();
            }
        }
        if stop.load(Ordering::Relaxed) || Instant::now() > deadline {
            respond(&stream, 408, "text/plain", b"request timeout\n", &[]);
            return Vec::new();
        }
        match stream.read(&mut chunk) {
            Ok(0) => return Vec::new(),
            Ok(n) => buf.extend_from_slice(&chunk[..n]),
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut
                ) => {}
            Err(_) => return Vec::new(),
        }
    }
}

fn answer(
    stream: TcpStream,
    req: &httparse::Request,
    rest: Vec<u8>,
    site: &Site,
    upgrade: &Upgrade,
) -> Vec<JoinHandle<()>> {
    let path = req.path.unwrap_or("/");
    let path = path.split_once('?').map_or(path, |(p, _)| p);
    if req.method != Some("GET") {
        respond(
            &stream,
            405,
            "text/plain",
            b"only GET\n",
            &[("Allow", "GET")],
        );
        return Vec::new();
    }
    if path == "/ws" {
        return websocket_upgrade(stream, req, rest, upgrade);
    }
    match site.get(path) {
        Some((ty, body)) => respond(&stream, 200, ty, &body, &[]),
        None => respond(&stream, 404, "text/plain", b"not found\n", &[]),
    }
    Vec::new()
}

/// The value of header `name` (case-insensitive), as text.
fn header<'a>(req: &'a httparse::Request, name: &str) -> Option<&'a str> {
    req.headers
        .iter()
        .find(|h| h.name.eq_ignore_ascii_case(name))
        .and_then(|h| std::str::from_utf8(h.value).ok())
        .map(str::trim)
}

/// Checks a WebSocket request (RFC 6455 §4.2.1), answers 101 and hands the stream over.
/// A browser's request must come from a page of this server (its `Origin` names the
/// `Host` it asked), so other sites a user visits cannot drive the characters.
fn websocket_upgrade(
    stream: TcpStream,
    req: &httparse::Request,
    rest: Vec<u8>,
    upgrade: &Upgrade,
) -> Vec<JoinHandle<()>> {
    let has_token = |name: &str, token: &str| {
        header(req, name)
            .is_some_and(|v| v.split(',').any(|t| t.trim().eq_ignore_ascii_case(token)))
    };
    let refuse = |status: u16, text: &str| {
        respond(
            &stream,
            status,
            "text/plain",
            format!("{text}\n").as_bytes(),
            &[],
        );
        Vec::new()
    };
    if !has_token("Upgrade", "websocket") || !has_token("Connection", "upgrade") {
        return refuse(400, "expected a WebSocket upgrade");
    }
    if header(req, "Sec-WebSocket-Version") != Some("13") {
        respond(
            &stream,
            426,
            "text/plain",
            b"WebSocket version 13 only\n",
            &[("Sec-WebSocket-Version", "13")],
        );
        return Vec::new();
    }
    let Some(key) = header(req, "Sec-WebSocket-Key") else {
        return refuse(400, "no Sec-WebSocket-Key");
    };
    if let Some(origin) = header(req, "Origin") {
        let host = origin.split_once("://").map_or(origin, |(_, h)| h);
        if Some(host) != header(req, "Host") {
            return refuse(403, "cross-origin WebSocket refused");
        }
    }
    let accept = tungstenite::handshake::derive_accept_key(key.as_bytes());
    let head = format!(
        "HTTP/1.1 101 Switching Protocols\r\nUpgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Accept: {accept}\r\n\r\n"
    );
    let deadline = Instant::now() + HEAD_TIMEOUT;
    let written = writer::write_by(&stream, head.as_bytes(), deadline);
    if written.is_err() || stream.set_read_timeout(None).is_err() {
        return Vec::new();
    }
    upgrade(stream, rest)
}

/// Writes a whole response (within [`HEAD_TIMEOUT`], however slowly the client reads)
/// and closes the connection.
fn respond(mut stream: &TcpStream, status: u16, ty: &str, body: &[u8], extra: &[(&str, &str)]) {
    let reason = match status {
        200 => "OK",
        400 => "Bad Request",
        403 => "Forbidden",
        404 => "Not Found",
        405 => "Method Not Allowed",
        408 => "Request Timeout",
        426 => "Upgrade Required",
        431 => "Request Header Fields Too Large",
        _ => "Service Unavailable",
    };
    let mut head = format!(
        "HTTP/1.1 {status} {reason}\r\nContent-Type: {ty}\r\nContent-Length: {}\r\nCache-Control: no-cache\r\nConnection: close\r\n",
        body.len()
    );
    for (name, value) in extra {
        head.push_str(&format!("{name}: {value}\r\n"));
    }
    head.push_str("\r\n");
    let deadline = Instant::now() + HEAD_TIMEOUT;
    let _ = writer::write_by(stream, head.as_bytes(), deadline)
        .and_then(|()| writer::write_by(stream, body, deadline));
    let _ = stream.shutdown(Shutdown::Write);
    // Let the client read the response before the socket closes (a close with unread
    // input would reset the connection).
    let _ = stream.set_read_timeout(Some(POLL));
    let until = Instant::now() + LINGER;
    let mut sink = [0u8; 1024];
    while Instant::now() < until && matches!(stream.read(&mut sink), Ok(n) if n > 0) {}
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn local_files_stay_inside_their_directory() {
        let dir = std::env::temp_dir().join(format!("gestus-http-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("build")).unwrap();
        std::fs::write(dir.join("build/three.module.js"), "export {}").unwrap();
        let dir = dir.canonicalize().unwrap();
        assert_eq!(
            local_file(&dir, "build/three.module.js").as_deref(),
            Some(&b"export {}"[..])
        );
        for bad in ["../etc/passwd", "build/../../x", "/etc/passwd", "", "build"] {
            assert_eq!(local_file(&dir, bad), None, "{bad}");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_import_map_points_at_the_chosen_three() {
        let skel = Skeleton::default_body();
        let site = Site::new(Three::Url("https://x.test/three@1/".into()), &skel).unwrap();
        let (_, page) = site.get("/").unwrap();
        let page = String::from_utf8(page).unwrap();
        assert!(page.contains(r#""three":"https://x.test/three@1/build/three.module.js""#));
        assert!(page.contains(r#""three/addons/":"https://x.test/three@1/examples/jsm/""#));
        let site = Site::new(Three::Url("</script><b>".into()), &skel).unwrap();
        assert!(!String::from_utf8(site.get("/").unwrap().1)
            .unwrap()
            .contains("</script><b>"));
        assert!(site.get("/three/build/three.module.js").is_none());
        assert_eq!(&site.get("/body.glb").unwrap().1[..4], b"glTF");
        assert!(Site::new(Three::Dir("/nonexistent".into()), &skel).is_err());
    }
}
