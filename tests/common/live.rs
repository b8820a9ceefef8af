//! A running `vocap capture` for the integration tests that talk to it
//! (`tests/capture.rs`, `tests/browser.rs`): start it, find its HTTP
//! address on stderr, poll `/status`, send raw requests.

use serde_json::Value;
use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// The `vocap` binary, logging warnings only.
pub fn vocap() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_vocap"));
    c.env("RUST_LOG", "vocap=warn");
    c
}

/// The small synthetic rig every test captures from.
pub const SMALL: &[&str] = &[
    "--synthetic",
    "starfish",
    "--cameras",
    "4",
    "--size",
    "160x120",
    "--loop-frames",
    "4",
    // 40 voxels: at 32 the starfish's 2k-triangle mesh loses an arm in one
    // of the four looped poses, so |E_t| never agrees for a reference.
    "--resolution",
    "40",
    "--listen",
    "127.0.0.1:0",
];

/// A running `vocap capture`, its HTTP address and the rest of its stderr.
pub struct Running {
    /// The process.
    pub child: Child,
    /// Where it serves HTTP.
    pub addr: SocketAddr,
    /// Its stderr lines after the start.
    pub stderr: mpsc::Receiver<String>,
}

/// Start `vocap capture ARGS` and wait until it serves.
pub fn start(args: &[&str]) -> Running {
    let mut command = vocap();
    command.arg("capture").args(args);
    start_command(command)
}

/// Start `command` (a `vocap capture`, perhaps through a shell that sets
/// limits first) and wait until it serves.
pub fn start_command(mut command: Command) -> Running {
    let mut child = command
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start vocap capture");
    let stderr = child.stderr.take().unwrap();
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    let deadline = Instant::now() + Duration::from_secs(120);
    let mut seen = Vec::new();
    let addr = loop {
        let left = deadline.saturating_duration_since(Instant::now());
        match rx.recv_timeout(left) {
            Ok(line) => {
                if let Some(rest) = line.split("status on http://").nth(1) {
                    break rest.trim_end_matches("/status").parse().unwrap();
                }
                seen.push(line);
            }
            Err(_) => {
                let _ = child.kill();
                panic!("vocap capture never served: {}", seen.join("\n"));
            }
        }
    };
    Running {
        child,
        addr,
        stderr: rx,
    }
}

impl Running {
    /// Wait for the exit; returns (success, stdout, stderr after the start).
    pub fn wait(mut self) -> (bool, String, String) {
        let deadline = Instant::now() + Duration::from_secs(120);
        let status = loop {
            if let Some(s) = self.child.try_wait().unwrap() {
                break s;
            }
            if Instant::now() > deadline {
                let _ = self.child.kill();
                panic!("vocap capture did not stop");
            }
            std::thread::sleep(Duration::from_millis(50));
        };
        let mut out = String::new();
        self.child
            .stdout
            .take()
            .unwrap()
            .read_to_string(&mut out)
            .unwrap();
        let err: Vec<String> = self.stderr.try_iter().collect();
        (status.success(), out, err.join("\n"))
    }

    /// `GET /status` as JSON.
    pub fn status(&self) -> Value {
        let (code, body) = request(self.addr, "GET /status HTTP/1.1\r\n\r\n");
        assert_eq!(code, 200, "{body}");
        serde_json::from_str(&body).unwrap()
    }

    /// Poll /status until `ok` holds (or fail after a minute).
    pub fn wait_for(&self, what: &str, ok: impl Fn(&Value) -> bool) -> Value {
        let deadline = Instant::now() + Duration::from_secs(60);
        loop {
            let s = self.status();
            if ok(&s) {
                return s;
            }
            assert!(Instant::now() < deadline, "never reached: {what}; last {s}");
            std::thread::sleep(Duration::from_millis(100));
        }
    }
}

/// Send a raw request (Host and Connection: close are added after the
/// request line when it ends in a blank line) and read the answer.
pub fn request(addr: SocketAddr, raw: &str) -> (u16, String) {
    try_request(addr, raw).expect("connect to vocap capture")
}

/// [`request`], or `None` when the connection is refused (the service has
/// closed its listener on the way out).
pub fn try_request(addr: SocketAddr, raw: &str) -> Option<(u16, String)> {
    let raw = match raw.split_once("\r\n") {
        Some((line, rest)) if line.contains("HTTP/1.1") => {
            format!("{line}\r\nHost: {addr}\r\nConnection: close\r\n{rest}")
        }
        _ => raw.to_string(),
    };
    let mut s = TcpStream::connect(addr).ok()?;
    s.set_read_timeout(Some(Duration::from_secs(20))).unwrap();
    if s.write_all(raw.as_bytes()).is_err() {
        return Some((0, String::new()));
    }
    let mut answer = String::new();
    let _ = s.read_to_string(&mut answer);
    let code = answer
        .split_whitespace()
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or(0);
    let body = answer
        .split_once("\r\n\r\n")
        .map(|(_, b)| b.to_string())
        .unwrap_or_default();
    Some((code, body))
}

/// `POST path` with an optional bearer token; the status code.
pub fn post(addr: SocketAddr, path: &str, token: Option<&str>) -> u16 {
    let auth = token
        .map(|t| format!("Authorization: Bearer {t}\r\n"))
        .unwrap_or_default();
    request(
        addr,
        &format!("POST {path} HTTP/1.1\r\n{auth}Content-Length: 0\r\n\r\n"),
    )
    .0
}

/// `GET path`: the status code and the raw body (binary endpoints).
pub fn get_bytes(addr: SocketAddr, path: &str) -> (u16, Vec<u8>) {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(20))).unwrap();
    write!(
        s,
        "GET {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n"
    )
    .unwrap();
    let mut answer = Vec::new();
    let _ = s.read_to_end(&mut answer);
    let split = answer
        .windows(4)
        .position(|w| w == b"\r\n\r\n")
        .unwrap_or(answer.len());
    let head = String::from_utf8_lossy(&answer[..split]).into_owned();
    let code = head
        .split_whitespace()
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or(0);
    let mut body = answer[(split + 4).min(answer.len())..].to_vec();
    if head
        .to_ascii_lowercase()
        .contains("transfer-encoding: chunked")
    {
        body = dechunk(&body);
    }
    (code, body)
}

/// Undo HTTP/1.1 chunked transfer encoding.
fn dechunk(mut b: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    while let Some(eol) = b.windows(2).position(|w| w == b"\r\n") {
        let size =
            usize::from_str_radix(String::from_utf8_lossy(&b[..eol]).trim(), 16).unwrap_or(0);
        if size == 0 {
            break;
        }
        out.extend_from_slice(&b[eol + 2..eol + 2 + size]);
        b = &b[eol + 2 + size + 2..];
    }
    out
}

/// Send SIGINT to the capture (as Ctrl-C).
pub fn interrupt(r: &Running) {
    let ok = Command::new("kill")
        .args(["-INT", &r.child.id().to_string()])
        .status()
        .unwrap()
        .success();
    assert!(ok, "kill -INT");
}
