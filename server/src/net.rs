//! The HTTP listener (docs/architecture.md §13 "Connections"): hyper's HTTP/1.1 (and HTTP/2)
//! server on the axum router, with the limits `axum::serve` does not set.
//! - **Header and idle timeout** (`--header-timeout-s`, default 10 s): a connection that has
//!   not sent a whole request head within it — a new one, or a keep-alive one between
//!   requests — is closed (hyper's `header_read_timeout`, which runs whenever the connection
//!   waits for a head).
//! - **Body timeout** (`--body-timeout-s`, default 30 s): a request body not received within
//!   it ends the request with 408 (the router's `RequestBodyTimeoutLayer`, `api/mod.rs`).
//! - **Connections per client address** (`--max-connections-per-client`, default 256) and in
//!   all (`--max-connections`, default: 90 % of the open-file limit): one past a cap is closed
//!   at once, before anything is read, and counted in `/metrics`. An upgraded WebSocket leaves
//!   hyper, so it no longer counts here (its own limits are in `api/ws.rs`).
//!
//! Without these, ~20 000 half-open requests exhausted the file descriptors and `/healthz`
//! stopped answering (issue 12 finding 6).

use axum::Router;
use hyper_util::rt::{TokioExecutor, TokioIo, TokioTimer};
use hyper_util::server::conn::auto;
use hyper_util::service::TowerToHyperService;
use std::collections::HashMap;
use std::future::Future;
use std::net::IpAddr;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::net::TcpListener;
use tower::ServiceExt;

/// The peer address of the connection a request came on (a request extension).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ClientAddr(pub std::net::SocketAddr);

/// The socket of the connection a request came on (a request extension), for
/// [`unsent_bytes`]. Valid while the connection lives: an upgraded WebSocket owns it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ClientFd(pub std::os::fd::RawFd);

/// `SIOCOUTQNSD` (linux/sockios.h): bytes in a TCP socket's send queue not yet sent.
const SIOCOUTQNSD: libc::Ioctl = 0x894B;

/// Bytes written to `fd` that TCP has not sent yet (the peer's receive window is full, or
/// they are about to go): a WebSocket writer sends a new state frame only when this is small,
/// so a slow reader gets fresh frames instead of a backlog (docs/architecture.md §13).
/// `None` if the socket cannot say.
#[allow(unsafe_code)]
pub fn unsent_bytes(fd: ClientFd) -> Option<usize> {
    let mut n: libc::c_int = 0;
    // SAFETY: `fd` is the live TCP socket of this connection (`ClientFd`), and SIOCOUTQNSD
    // writes one c_int to the pointer given, which points at `n`.
    let r = unsafe { libc::ioctl(fd.0, SIOCOUTQNSD, &mut n as *mut libc::c_int) };
    (r == 0).then(|| usize::try_from(n).unwrap_or(0))
}

/// The kernel send buffer of an upgraded WebSocket, bytes (Linux doubles it for bookkeeping):
/// about 30 state frames of a 6-joint arm. It bounds what a client that stops reading holds
/// in the kernel (autotuned, it grows to MBs); per 100 ms round trip it carries 640 KB/s,
/// five times what 60 Hz frames need (docs/architecture.md §13).
pub const WS_SEND_BUFFER_BYTES: usize = 64 * 1024;

/// Prepares an upgraded WebSocket's socket for [`unsent_bytes`] gating
/// (docs/architecture.md §13): `TCP_NODELAY`, so a frame leaves at once instead of waiting
/// for the ACK of the one before (with Nagle on, a fast reader's frames sit unsent for up to
/// a delayed-ACK time, 40 ms, and gating would skip them), and `SO_SNDBUF`
/// [`WS_SEND_BUFFER_BYTES`]. Fails with the OS error of the first option refused.
#[allow(unsafe_code)]
pub fn tune_websocket(fd: ClientFd) -> std::io::Result<()> {
    let set = |level: libc::c_int, name: libc::c_int, value: libc::c_int| {
        // SAFETY: `fd` is the live TCP socket of this connection (`ClientFd`); the option
        // value is one c_int, passed by pointer with its exact size.
        let r = unsafe {
            libc::setsockopt(
                fd.0,
                level,
                name,
                &value as *const libc::c_int as *const libc::c_void,
                std::mem::size_of::<libc::c_int>() as libc::socklen_t,
            )
        };
        if r == 0 {
            Ok(())
        } else {
            Err(std::io::Error::last_os_error())
        }
    };
    set(libc::IPPROTO_TCP, libc::TCP_NODELAY, 1)?;
    let bytes = libc::c_int::try_from(WS_SEND_BUFFER_BYTES).unwrap_or(libc::c_int::MAX);
    set(libc::SOL_SOCKET, libc::SO_SNDBUF, bytes)
}

/// The listener's limits.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Limits {
    pub header_timeout: Duration,
    pub max_per_client: usize,
    pub max_total: usize,
}

/// Connections refused at a cap (for `/metrics`).
#[derive(Debug, Default)]
pub struct Refused {
    pub per_client: AtomicU64,
    pub total: AtomicU64,
}

/// Open connections per client address, and in all.
#[derive(Default)]
struct Counts {
    per_client: HashMap<IpAddr, usize>,
    total: usize,
}

/// One open connection's place in [`Counts`]; given back when dropped.
struct Slot {
    counts: Arc<Mutex<Counts>>,
    ip: IpAddr,
}

impl Slot {
    /// A place for a connection from `ip`, or which cap it hit.
    fn take(counts: &Arc<Mutex<Counts>>, ip: IpAddr, limits: &Limits) -> Result<Self, Cap> {
        let mut c = counts.lock().unwrap_or_else(|p| p.into_inner());
        if c.total >= limits.max_total {
            return Err(Cap::Total);
        }
        let n = c.per_client.entry(ip).or_insert(0);
        if *n >= limits.max_per_client {
            return Err(Cap::PerClient);
        }
        *n += 1;
        c.total += 1;
        Ok(Self {
            counts: counts.clone(),
            ip,
        })
    }
}

impl Drop for Slot {
    fn drop(&mut self) {
        let mut c = self.counts.lock().unwrap_or_else(|p| p.into_inner());
        c.total = c.total.saturating_sub(1);
        if let Some(n) = c.per_client.get_mut(&self.ip) {
            *n -= 1;
            if *n == 0 {
                c.per_client.remove(&self.ip);
            }
        }
    }
}

#[derive(Debug, PartialEq, Eq)]
enum Cap {
    PerClient,
    Total,
}

/// The soft open-file limit of this process (`/proc/self/limits`), if it can be read.
pub fn open_file_limit() -> Option<usize> {
    let limits = std::fs::read_to_string("/proc/self/limits").ok()?;
    let line = limits.lines().find(|l| l.starts_with("Max open files"))?;
    line.split_whitespace().nth(3)?.parse().ok()
}

/// The default total cap: 90 % of the open-file limit (the rest for the store, the bridge's
/// sockets, files), or 10 000 when the limit cannot be read.
pub fn default_max_total() -> usize {
    open_file_limit().map_or(10_000, |n| n / 10 * 9)
}

/// Serves `app` on `listener` until `shutdown` resolves, then lets open requests finish (at
/// most 10 s).
pub async fn serve(
    listener: TcpListener,
    app: Router,
    limits: Limits,
    refused: Arc<Refused>,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> std::io::Result<()> {
    let counts = Arc::new(Mutex::new(Counts::default()));
    let graceful = hyper_util::server::graceful::GracefulShutdown::new();
    let mut builder = auto::Builder::new(TokioExecutor::new());
    builder
        .http1()
        .timer(TokioTimer::new())
        .header_read_timeout(limits.header_timeout);
    builder
        .http2()
        .timer(TokioTimer::new())
        .keep_alive_interval(Some(limits.header_timeout));
    tokio::pin!(shutdown);
    loop {
        let (stream, peer) = tokio::select! {
            r = listener.accept() => match r {
                Ok(x) => x,
                Err(e) => {
                    // Out of descriptors (EMFILE/ENFILE) or a connection reset before it was
                    // accepted: wait a little rather than spin.
                    tracing::warn!(error = %e, "accept failed");
                    tokio::time::sleep(Duration::from_millis(50)).await;
                    continue;
                }
            },
            () = &mut shutdown => break,
        };
        let slot = match Slot::take(&counts, peer.ip(), &limits) {
            Ok(s) => s,
            Err(cap) => {
                let counter = match cap {
                    Cap::PerClient => &refused.per_client,
                    Cap::Total => &refused.total,
                };
                counter.fetch_add(1, Ordering::Relaxed);
                drop(stream);
                continue;
            }
        };
        let fd = ClientFd(std::os::fd::AsRawFd::as_raw_fd(&stream));
        let service = TowerToHyperService::new(app.clone().map_request(
            move |mut req: axum::http::Request<hyper::body::Incoming>| {
                req.extensions_mut().insert(ClientAddr(peer));
                req.extensions_mut().insert(fd);
                req
            },
        ));
        let conn = builder
            .serve_connection_with_upgrades(TokioIo::new(stream), service)
            .into_owned();
        let conn = graceful.watch(conn);
        tokio::spawn(async move {
            if let Err(e) = conn.await {
                tracing::debug!(error = %e, "connection ended with an error");
            }
            drop(slot);
        });
    }
    drop(listener);
    if tokio::time::timeout(Duration::from_secs(10), graceful.shutdown())
        .await
        .is_err()
    {
        tracing::warn!("requests still open 10 s after the shutdown began; stopping anyway");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slots_count_per_client_and_in_all() {
        let counts = Arc::new(Mutex::new(Counts::default()));
        let limits = Limits {
            header_timeout: Duration::from_secs(1),
            max_per_client: 2,
            max_total: 3,
        };
        let a: IpAddr = "10.0.0.1".parse().unwrap();
        let b: IpAddr = "10.0.0.2".parse().unwrap();
        let a1 = Slot::take(&counts, a, &limits).unwrap();
        let _a2 = Slot::take(&counts, a, &limits).unwrap();
        assert_eq!(Slot::take(&counts, a, &limits).err(), Some(Cap::PerClient));
        let _b1 = Slot::take(&counts, b, &limits).unwrap();
        assert_eq!(Slot::take(&counts, b, &limits).err(), Some(Cap::Total));
        drop(a1);
        assert!(Slot::take(&counts, b, &limits).is_ok());
        assert!(open_file_limit().is_some_and(|n| n > 0));
    }
}
