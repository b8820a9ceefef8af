//! The HTTP server's connections, bounded so that no client can take what
//! the capture needs: a connection that sends or receives nothing for
//! [`IDLE_TIMEOUT`] is closed (a request's headers must start arriving
//! within it too), and at most [`MAX_CONNECTIONS`] are open at once; a new
//! one beyond that closes the one idle longest. A flood of silent
//! connections thus never fills the process's file table (the recorder
//! opens files too: with the usual limit of 1,024, 1,124 idle connections
//! used to stop a recording), and `/status` and the live page keep
//! answering under it.

use axum::serve::Listener;
use std::collections::HashMap;
use std::future::Future;
use std::pin::Pin;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::task::{Context, Poll};
use std::time::{Duration, Instant};
use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::Notify;
use tokio::sync::futures::OwnedNotified;
use tokio::time::Sleep;

/// A connection silent this long (no byte either way) is closed.
pub const IDLE_TIMEOUT: Duration = Duration::from_secs(10);

/// Open connections at most; far below the usual limit of 1,024 open
/// files, which the capture and the recorder share.
pub const MAX_CONNECTIONS: usize = 256;

/// One open connection, as the registry sees it.
struct Entry {
    /// Milliseconds since the registry's epoch of its last byte.
    last: Arc<AtomicU64>,
    /// Told when the connection is to close.
    close: Arc<Notify>,
}

#[derive(Default)]
struct Registry {
    next: u64,
    open: HashMap<u64, Entry>,
}

/// A TCP listener whose connections are bounded in number and idle time.
pub struct BoundedListener {
    inner: TcpListener,
    registry: Arc<Mutex<Registry>>,
    epoch: Instant,
    max: usize,
    idle: Duration,
}

impl BoundedListener {
    /// Wrap `inner` with at most `max` connections, each closed after
    /// `idle` without a byte.
    pub fn new(inner: TcpListener, max: usize, idle: Duration) -> Self {
        Self {
            inner,
            registry: Arc::default(),
            epoch: Instant::now(),
            max: max.max(1),
            idle,
        }
    }
}

fn lock(r: &Mutex<Registry>) -> std::sync::MutexGuard<'_, Registry> {
    r.lock().unwrap_or_else(|e| e.into_inner())
}

impl Listener for BoundedListener {
    type Io = BoundedStream;
    type Addr = std::net::SocketAddr;

    async fn accept(&mut self) -> (Self::Io, Self::Addr) {
        let (stream, addr) = Listener::accept(&mut self.inner).await;
        let now = self.epoch.elapsed().as_millis() as u64;
        let last = Arc::new(AtomicU64::new(now));
        let close = Arc::new(Notify::new());
        let id = {
            let mut r = lock(&self.registry);
            if r.open.len() >= self.max {
                // Make room: close the connection idle longest.
                let oldest = r
                    .open
                    .iter()
                    .min_by_key(|(_, e)| e.last.load(Ordering::Relaxed))
                    .map(|(&id, _)| id);
                if let Some(e) = oldest.and_then(|id| r.open.remove(&id)) {
                    e.close.notify_one();
                }
            }
            r.next += 1;
            let id = r.next;
            r.open.insert(
                id,
                Entry {
                    last: last.clone(),
                    close: close.clone(),
                },
            );
            id
        };
        let io = BoundedStream {
            stream,
            closed: Box::pin(close.notified_owned()),
            idle: Box::pin(tokio::time::sleep(self.idle)),
            timeout: self.idle,
            last,
            epoch: self.epoch,
            registry: self.registry.clone(),
            id,
        };
        (io, addr)
    }

    fn local_addr(&self) -> std::io::Result<Self::Addr> {
        self.inner.local_addr()
    }
}

/// A connection of a [`BoundedListener`]: reads end (EOF) when it is
/// closed to make room, and fail with `TimedOut` after its idle time.
pub struct BoundedStream {
    stream: TcpStream,
    closed: Pin<Box<OwnedNotified>>,
    idle: Pin<Box<Sleep>>,
    timeout: Duration,
    last: Arc<AtomicU64>,
    epoch: Instant,
    registry: Arc<Mutex<Registry>>,
    id: u64,
}

impl BoundedStream {
    /// A byte went through: restart the idle clock.
    fn touch(&mut self) {
        self.last
            .store(self.epoch.elapsed().as_millis() as u64, Ordering::Relaxed);
        let deadline = tokio::time::Instant::now() + self.timeout;
        self.idle.as_mut().reset(deadline);
    }

    /// `Some` when the connection must end now: closed to make room (end
    /// of stream) or idle too long (an error).
    fn ended(&mut self, cx: &mut Context<'_>) -> Option<std::io::Result<()>> {
        if self.closed.as_mut().poll(cx).is_ready() {
            return Some(Ok(()));
        }
        if self.idle.as_mut().poll(cx).is_ready() {
            return Some(Err(std::io::Error::new(
                std::io::ErrorKind::TimedOut,
                "idle connection closed",
            )));
        }
        None
    }
}

impl Drop for BoundedStream {
    fn drop(&mut self) {
        lock(&self.registry).open.remove(&self.id);
    }
}

impl AsyncRead for BoundedStream {
    fn poll_read(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<std::io::Result<()>> {
        let before = buf.filled().len();
        match Pin::new(&mut self.stream).poll_read(cx, buf) {
            Poll::Ready(Ok(())) => {
                if buf.filled().len() > before {
                    self.touch();
                }
                Poll::Ready(Ok(()))
            }
            Poll::Ready(Err(e)) => Poll::Ready(Err(e)),
            Poll::Pending => match self.ended(cx) {
                Some(end) => Poll::Ready(end),
                None => Poll::Pending,
            },
        }
    }
}

impl AsyncWrite for BoundedStream {
    fn poll_write(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &[u8],
    ) -> Poll<std::io::Result<usize>> {
        match Pin::new(&mut self.stream).poll_write(cx, buf) {
            Poll::Ready(Ok(n)) => {
                if n > 0 {
                    self.touch();
                }
                Poll::Ready(Ok(n))
            }
            Poll::Ready(Err(e)) => Poll::Ready(Err(e)),
            // A client that reads nothing is as idle as one that sends
            // nothing.
            Poll::Pending => match self.ended(cx) {
                Some(Ok(())) => Poll::Ready(Err(std::io::ErrorKind::ConnectionAborted.into())),
                Some(Err(e)) => Poll::Ready(Err(e)),
                None => Poll::Pending,
            },
        }
    }

    fn poll_flush(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<std::io::Result<()>> {
        Pin::new(&mut self.stream).poll_flush(cx)
    }

    fn poll_shutdown(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<std::io::Result<()>> {
        Pin::new(&mut self.stream).poll_shutdown(cx)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tokio::io::{AsyncReadExt, AsyncWriteExt};

    async fn echo_server(
        max: usize,
        idle: Duration,
    ) -> (std::net::SocketAddr, Arc<Mutex<Registry>>) {
        let inner = TcpListener::bind("127.0.0.1:0").await.unwrap();
        let mut listener = BoundedListener::new(inner, max, idle);
        let addr = Listener::local_addr(&listener).unwrap();
        let registry = listener.registry.clone();
        tokio::spawn(async move {
            loop {
                let (mut io, _) = Listener::accept(&mut listener).await;
                tokio::spawn(async move {
                    let mut b = [0u8; 64];
                    while let Ok(n) = io.read(&mut b).await {
                        if n == 0 || io.write_all(&b[..n]).await.is_err() {
                            break;
                        }
                    }
                });
            }
        });
        (addr, registry)
    }

    /// Reads until the server closes the connection; true when it did
    /// before `limit`.
    async fn closed_within(s: &mut tokio::net::TcpStream, limit: Duration) -> bool {
        let mut b = [0u8; 8];
        matches!(
            tokio::time::timeout(limit, s.read(&mut b)).await,
            Ok(Ok(0)) | Ok(Err(_))
        )
    }

    #[tokio::test]
    async fn a_silent_connection_is_closed_and_a_talking_one_is_not() {
        let (addr, _) = echo_server(8, Duration::from_millis(300)).await;
        let mut silent = tokio::net::TcpStream::connect(addr).await.unwrap();
        let mut talking = tokio::net::TcpStream::connect(addr).await.unwrap();
        for _ in 0..4 {
            talking.write_all(b"x").await.unwrap();
            let mut b = [0u8; 1];
            talking.read_exact(&mut b).await.unwrap();
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
        assert!(closed_within(&mut silent, Duration::from_secs(5)).await);
        talking.write_all(b"y").await.unwrap();
        let mut b = [0u8; 1];
        talking.read_exact(&mut b).await.unwrap();
        assert_eq!(&b, b"y", "still served");
    }

    #[tokio::test]
    async fn beyond_the_cap_the_connection_idle_longest_makes_room() {
        let (addr, registry) = echo_server(4, Duration::from_secs(60)).await;
        let mut idle = Vec::new();
        for _ in 0..4 {
            idle.push(tokio::net::TcpStream::connect(addr).await.unwrap());
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        let mut fresh = tokio::net::TcpStream::connect(addr).await.unwrap();
        fresh.write_all(b"z").await.unwrap();
        let mut b = [0u8; 1];
        fresh.read_exact(&mut b).await.unwrap();
        assert!(
            closed_within(&mut idle[0], Duration::from_secs(5)).await,
            "the oldest went"
        );
        assert!(lock(&registry).open.len() <= 4);
    }
}
