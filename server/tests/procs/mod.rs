//! Real `vguide-server` processes for the integration tests (durability, cluster): started
//! on a free loopback port, ready once their own `/healthz` answers.
#![allow(dead_code)]

use std::io::{Read, Write};
use std::net::TcpStream;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A server process, killed when dropped: a test that fails midway leaves no server behind
/// (one would hold the test's stderr open and keep the test run from ending).
pub struct Server(pub Child);

impl std::ops::Deref for Server {
    type Target = Child;
    fn deref(&self) -> &Child {
        &self.0
    }
}

impl std::ops::DerefMut for Server {
    fn deref_mut(&mut self) -> &mut Child {
        &mut self.0
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Starts the server with `--database-url url` and `args` on a free port; returns it and its port once
/// `/healthz` answers 200. A port can be taken between probing it and the server binding it
/// (the Postgres test next door probes ports too: CI once sent this test's requests to a
/// Postgres, which reset them), so a server that exits is started again on another port, and
/// readiness is the server's own answer, not any TCP accept.
pub fn start(url: &str, args: &[&str]) -> (Server, u16) {
    for _attempt in 0..5 {
        let port = free_port();
        let mut child = Command::new(env!("CARGO_BIN_EXE_vguide-server"))
            .args([
                "--bind",
                &format!("127.0.0.1:{port}"),
                "--database-url",
                url,
            ])
            .args(args)
            .stdout(Stdio::null())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("start vguide-server");
        let t0 = Instant::now();
        loop {
            if child.try_wait().expect("poll vguide-server").is_some() {
                break; // could not bind: try another port
            }
            if healthy(port) {
                return (Server(child), port);
            }
            assert!(
                t0.elapsed() < Duration::from_secs(30),
                "server did not start"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }
    panic!("vguide-server exited at start five times");
}

/// Whether a vguide server answers `GET /healthz` with 200 on `port`.
pub fn healthy(port: u16) -> bool {
    let Ok(mut s) = TcpStream::connect(("127.0.0.1", port)) else {
        return false;
    };
    let req = "GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n";
    let mut out = String::new();
    s.write_all(req.as_bytes()).is_ok()
        && s.read_to_string(&mut out).is_ok()
        && out.starts_with("HTTP/1.1 200")
        && out.contains("instance")
}
