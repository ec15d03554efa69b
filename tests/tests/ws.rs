//! WebSocket end to end: frame rate, latest-value delivery to a client that stops reading,
//! events, observers, origin check, message rate limit.

use futures_util::StreamExt;
use reqwest::StatusCode;
use serde_json::json;
use std::time::{Duration, Instant};
use tokio_tungstenite::tungstenite::client::IntoClientRequest;
use vguide_tests::{Backend, TestServer, backend_tests};

async fn count_states(ws: &mut vguide_tests::Ws, secs: f64) -> anyhow::Result<(usize, Vec<u64>)> {
    let t0 = Instant::now();
    let mut n = 0;
    let mut ticks = Vec::new();
    while t0.elapsed().as_secs_f64() < secs {
        let v = ws.next_json(Duration::from_secs(2)).await?;
        if v["type"] == "state" {
            n += 1;
            ticks.push(v["state"]["tick"].as_u64().unwrap());
        }
    }
    Ok((n, ticks))
}

#[tokio::test]
async fn frames_arrive_at_the_requested_rate() -> anyhow::Result<()> {
    let srv = TestServer::spawn().await?;
    let api = srv.api();
    let s = api.create_session(&json!({ "clock": "realtime" })).await?;
    for rate in [20.0, 100.0] {
        let mut ws = s.ws(rate, false).await?;
        let hello = ws.next_of("hello", Duration::from_secs(5)).await?;
        assert_eq!(hello["can_control"], false);
        assert_eq!(hello["robot"]["joint_names"].as_array().unwrap().len(), 6);
        let secs = 2.0;
        let (n, ticks) = count_states(&mut ws, secs).await?;
        let want = rate * secs;
        assert!(
            (n as f64) > 0.8 * want && (n as f64) < 1.15 * want,
            "{n} frames in {secs} s at {rate} Hz"
        );
        assert!(
            ticks.windows(2).all(|w| w[1] > w[0]),
            "frames carry increasing ticks"
        );
    }
    // The rate can be changed on an open connection.
    let mut ws = s.ws(10.0, false).await?;
    ws.send(&json!({ "type": "rate", "rate_hz": 50 })).await?;
    tokio::time::sleep(Duration::from_millis(200)).await;
    let (n, _) = count_states(&mut ws, 1.0).await?;
    assert!(n > 35, "{n} frames in 1 s after asking for 50 Hz");
    // Out-of-range rates are refused at the upgrade.
    let url = format!("{}/api/v1/sessions/{}/ws?rate_hz=500", api.base, s.id);
    let r = api.http.get(&url).send().await?;
    assert_eq!(r.status(), StatusCode::UNPROCESSABLE_ENTITY);
    Ok(())
}

/// A client that stops reading does not slow the 1 kHz loop or the other clients.
#[tokio::test]
async fn a_client_that_stops_reading_does_not_stall_the_loop() -> anyhow::Result<()> {
    let srv = TestServer::spawn().await?;
    let api = srv.api();
    let s = api.create_session(&json!({ "clock": "realtime" })).await?;
    let stalled = s.ws(250.0, false).await?; // never read
    let mut reader = s.ws(50.0, false).await?;
    let t0_state = s.state().await?;
    let t0 = Instant::now();
    let (frames, _) = count_states(&mut reader, 4.0).await?;
    let wall = t0.elapsed().as_secs_f64();
    let t1_state = s.state().await?;
    let ticks = t1_state["tick"].as_u64().unwrap() - t0_state["tick"].as_u64().unwrap();
    // The loop kept its 1 kHz pace (allowing for this VM's vCPU preemption).
    assert!(
        ticks as f64 > 0.8 * wall * 1000.0,
        "{ticks} ticks in {wall:.2} s"
    );
    assert!(frames > 150, "the other client got only {frames} frames");
    let missed = t1_state["stats"]["missed_deadlines"].as_u64().unwrap()
        - t0_state["stats"]["missed_deadlines"].as_u64().unwrap();
    // How many deadlines this VM misses is a benchmark's number (the soak prints it; CI saw
    // 13.7 % with five real-time tests in parallel on two cores); a stalled loop would miss
    // nearly all of them.
    eprintln!("{missed} missed deadlines in {ticks} ticks beside a stalled client");
    assert!(
        (missed as f64) < 0.5 * ticks as f64,
        "{missed} missed deadlines in {ticks} ticks"
    );
    // No assertion on `vguide_ws_frames_skipped_total` here: a client that never reads
    // first fills the kernel's socket buffers (a 64 KiB send buffer and its own receive
    // buffer), and then its writer skips every frame; that is `a_slow_reader_gets_fresh_frames`.
    drop(stalled);
    Ok(())
}

#[tokio::test]
async fn observers_origin_and_rate_limit() -> anyhow::Result<()> {
    let srv = TestServer::spawn().await?;
    let api = srv.api();
    let s = api.create_session(&json!({ "clock": "manual" })).await?;
    // Observers see everything but cannot control.
    let mut obs = s.ws(60.0, false).await?;
    obs.next_of("hello", Duration::from_secs(5)).await?;
    obs.send(&json!({ "type": "mode", "mode": "soft" })).await?;
    let e = obs.next_of("error", Duration::from_secs(5)).await?;
    assert_eq!(e["code"], "forbidden");
    // …until they authenticate.
    obs.send(&json!({ "type": "auth", "token": s.token }))
        .await?;
    obs.send(&json!({ "type": "mode", "mode": "soft" })).await?;
    tokio::time::sleep(Duration::from_millis(100)).await;
    s.step(5).await?;
    assert_eq!(s.state().await?["mode"], "soft");
    // A wrong token at the upgrade is refused.
    let url = format!("{}/api/v1/sessions/{}/ws?token=nope", api.base, s.id);
    let r = api.http.get(&url).send().await?;
    assert_eq!(r.status(), StatusCode::FORBIDDEN);
    // Origin check: a foreign browser origin is refused, the server's own is fine.
    let ws_url = format!(
        "{}/api/v1/sessions/{}/ws",
        api.base.replacen("http", "ws", 1),
        s.id
    );
    let mut req = ws_url.clone().into_client_request()?;
    req.headers_mut()
        .insert("origin", "http://evil.example".parse()?);
    match tokio_tungstenite::connect_async(req).await {
        Err(tokio_tungstenite::tungstenite::Error::Http(resp)) => {
            assert_eq!(resp.status(), StatusCode::FORBIDDEN)
        }
        other => panic!("a foreign origin was accepted: {other:?}"),
    }
    let mut req = ws_url.into_client_request()?;
    req.headers_mut()
        .insert("origin", format!("http://{}", srv.addr).parse()?);
    assert!(tokio_tungstenite::connect_async(req).await.is_ok());
    // Message rate limit (200/s): a burst of 300 gets `rate_limited` errors…
    let mut ws = s.ws(1.0, true).await?;
    for _ in 0..300 {
        ws.send(&json!({ "type": "release" })).await?;
    }
    let e = ws.next_of("error", Duration::from_secs(5)).await?;
    assert_eq!(e["code"], "rate_limited");
    // …and a flood of more than twice the limit closes the connection.
    let mut ws = s.ws(1.0, true).await?;
    for _ in 0..2000 {
        // The server may close the connection before the flood ends: that is the point.
        if ws.send(&json!({ "type": "release" })).await.is_err() {
            break;
        }
    }
    let mut closed = false;
    let deadline = Instant::now() + Duration::from_secs(5);
    while Instant::now() < deadline {
        match tokio::time::timeout(Duration::from_secs(2), ws.ws.next()).await {
            Ok(Some(Ok(tokio_tungstenite::tungstenite::Message::Close(_))))
            | Ok(None)
            | Ok(Some(Err(_))) => {
                closed = true;
                break;
            }
            Ok(Some(Ok(_))) => {}
            Err(_) => break,
        }
    }
    assert!(closed, "a flooding client was not disconnected");
    Ok(())
}

// The one test here that goes through storage runs on both backends.
backend_tests!(guide_and_mode_changes_are_pushed);

async fn guide_and_mode_changes_are_pushed(backend: Backend) -> anyhow::Result<()> {
    let srv = TestServer::spawn_with_backend(backend).await?;
    let api = srv.api();
    let kps = json!([
        { "position": [0.45, 0.05, 0.35], "orientation": [0, 1, 0, 0] },
        { "position": [0.50, 0.15, 0.35], "orientation": [0, 1, 0, 0] },
        { "position": [0.55, 0.25, 0.35], "orientation": [0, 1, 0, 0] },
    ]);
    let g = api.create_guide("pushed", &kps).await?;
    let id = g["id"].as_i64().unwrap();
    let s = api
        .create_session(&json!({ "clock": "realtime", "guide_id": id }))
        .await?;
    let mut ws = s.ws(30.0, false).await?;
    let hello = ws.next_of("hello", Duration::from_secs(5)).await?;
    assert_eq!(hello["guide"]["version"], 1);
    // An edit over REST by another client reaches the viewer as the new version.
    let t0 = Instant::now();
    let r = api
        .put(
            &format!("/api/v1/guides/{id}/key_points/1"),
            None,
            &json!({ "position": [0.5, 0.16, 0.36], "orientation": [0, 1, 0, 0] }),
        )
        .await?;
    assert_eq!(r.status, StatusCode::CREATED);
    let gc = ws.next_of("guide_changed", Duration::from_secs(5)).await?;
    assert_eq!(gc["guide"]["version"], 2);
    assert_eq!(
        gc["guide"]["key_points"][1]["position"],
        json!([0.5, 0.16, 0.36])
    );
    let push = t0.elapsed();
    eprintln!(
        "WS edit → guide_changed push ({}): {:.1} ms",
        backend.name(),
        push.as_secs_f64() * 1e3
    );
    assert!(push < Duration::from_millis(500));
    // A few more for the record.
    for k in 0..5 {
        let t0 = Instant::now();
        api.put(&format!("/api/v1/guides/{id}/key_points/1"), None, &json!({ "position": [0.5, 0.16 + 0.002 * k as f64, 0.37], "orientation": [0, 1, 0, 0] }))
            .await?;
        let rest = t0.elapsed();
        ws.next_of("guide_changed", Duration::from_secs(5)).await?;
        eprintln!(
            "WS edit: REST {:.1} ms, push {:.1} ms",
            rest.as_secs_f64() * 1e3,
            t0.elapsed().as_secs_f64() * 1e3
        );
    }
    // Mode changes by REST are pushed too.
    s.mode("guided").await?;
    assert_eq!(
        ws.next_of("mode_changed", Duration::from_secs(5)).await?["mode"],
        "guided"
    );
    Ok(())
}

/// A raw WebSocket connection (handshake by hand) that can send frames no client library
/// would: issue 12 finding 12, malformed frames must end with a close code.
async fn raw_ws(srv: &TestServer, session: &str) -> anyhow::Result<tokio::net::TcpStream> {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let mut tcp = tokio::net::TcpStream::connect(srv.addr).await?;
    let req = format!(
        "GET /api/v1/sessions/{session}/ws HTTP/1.1\r\nHost: {}\r\nUpgrade: websocket\r\n\
         Connection: Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n\
         Sec-WebSocket-Version: 13\r\n\r\n",
        srv.addr
    );
    tcp.write_all(req.as_bytes()).await?;
    let mut head = Vec::new();
    while !head.ends_with(b"\r\n\r\n") {
        let mut b = [0u8; 1];
        tcp.read_exact(&mut b).await?;
        head.push(b[0]);
    }
    let head = String::from_utf8_lossy(&head);
    anyhow::ensure!(head.starts_with("HTTP/1.1 101"), "{head}");
    Ok(tcp)
}

/// Reads server frames (unmasked) until a close frame; returns its code, or `None` if the
/// connection ended without one.
async fn close_code_of(tcp: &mut tokio::net::TcpStream) -> anyhow::Result<Option<u16>> {
    use tokio::io::AsyncReadExt;
    let read = async {
        loop {
            let mut h = [0u8; 2];
            if tcp.read_exact(&mut h).await.is_err() {
                return Ok(None);
            }
            let len = match h[1] & 0x7f {
                126 => {
                    let mut l = [0u8; 2];
                    tcp.read_exact(&mut l).await?;
                    u16::from_be_bytes(l) as usize
                }
                127 => {
                    let mut l = [0u8; 8];
                    tcp.read_exact(&mut l).await?;
                    u64::from_be_bytes(l) as usize
                }
                n => n as usize,
            };
            let mut payload = vec![0u8; len];
            tcp.read_exact(&mut payload).await?;
            if h[0] & 0x0f == 0x8 {
                return anyhow::Ok(
                    (payload.len() >= 2).then(|| u16::from_be_bytes([payload[0], payload[1]])),
                );
            }
        }
    };
    tokio::time::timeout(Duration::from_secs(10), read).await?
}

#[tokio::test]
async fn malformed_frames_end_with_a_close_code() -> anyhow::Result<()> {
    use tokio::io::AsyncWriteExt;
    let srv = TestServer::spawn().await?;
    let s = srv
        .api()
        .create_session(&json!({ "clock": "manual" }))
        .await?;
    // (first bytes of the frame, payload, masked, the close code RFC 6455 §7.4.1 asks for)
    let mut big = vec![0x81u8, 0x80 | 127];
    big.extend_from_slice(&(1u64 << 20).to_be_bytes());
    big.extend_from_slice(&[0; 4]);
    let cases: [(&str, Vec<u8>, u16); 4] = [
        // A text frame whose payload is not UTF-8.
        ("not UTF-8", vec![0x81, 0x81, 0, 0, 0, 0, 0xff], 1007),
        // A frame with a reserved bit set.
        ("reserved bit", vec![0xc1, 0x81, 0, 0, 0, 0, b'x'], 1002),
        // A client frame without a mask.
        ("unmasked", vec![0x81, 0x01, b'x'], 1002),
        // A message announced at 1 MiB, over the 64 KiB limit.
        ("too big", big, 1009),
    ];
    for (what, frame, want) in cases {
        let mut tcp = raw_ws(&srv, &s.id).await?;
        tcp.write_all(&frame).await?;
        let got = close_code_of(&mut tcp).await?;
        eprintln!("WS {what}: close code {got:?}");
        assert_eq!(got, Some(want), "{what}");
    }
    // The server goes on serving.
    assert_eq!(srv.api().get("/healthz").await?.status, StatusCode::OK);
    srv.stop().await?;
    Ok(())
}

/// Issue 12 item 3: a slow reader (a 2 KiB receive buffer, one message every 100 ms, frames
/// asked at 60 Hz) gets fresh frames, not a backlog — the server writes a state frame only
/// when the socket has sent what it was given (docs/architecture.md §13) — and the skipped
/// frames are counted.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_slow_reader_gets_fresh_frames() -> anyhow::Result<()> {
    let srv = TestServer::spawn().await?;
    let api = srv.api();
    let s = api.create_session(&json!({ "clock": "realtime" })).await?;
    let skipped = |m: &str| -> u64 {
        m.lines()
            .find_map(|l| l.strip_prefix("vguide_ws_frames_skipped_total "))
            .and_then(|v| v.trim().parse().ok())
            .unwrap_or(0)
    };
    let skipped0 = skipped(api.get("/metrics").await?.json.as_str().unwrap_or_default());
    let socket = tokio::net::TcpSocket::new_v4()?;
    socket.set_recv_buffer_size(2048)?;
    let tcp = socket.connect(srv.addr).await?;
    let url = format!("ws://{}{}?rate_hz=60", srv.addr, s.path("/ws"));
    let config =
        tokio_tungstenite::tungstenite::protocol::WebSocketConfig::default().read_buffer_size(1024);
    let (mut ws, _) =
        tokio_tungstenite::client_async_with_config(url.into_client_request()?, tcp, Some(config))
            .await?;
    let period = Duration::from_millis(100);
    let t0 = Instant::now();
    let mut ages_ms = Vec::new();
    let mut frame_bytes = 0;
    while t0.elapsed() < Duration::from_secs(5) {
        tokio::time::sleep(period).await;
        let msg = tokio::time::timeout(Duration::from_secs(2), ws.next())
            .await?
            .expect("open")?;
        let Ok(text) = msg.into_text() else { continue };
        let v: serde_json::Value = serde_json::from_str(&text)?;
        if v["type"] != "state" || t0.elapsed() < Duration::from_secs(1) {
            continue;
        }
        frame_bytes = text.len();
        let now_ms = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)?
            .as_secs_f64()
            * 1e3;
        ages_ms.push(now_ms - v["server_time_ms"].as_f64().unwrap_or(0.0));
    }
    ages_ms.sort_by(f64::total_cmp);
    let worst = ages_ms.last().copied().unwrap_or(f64::INFINITY);
    eprintln!(
        "slow reader: {} frames of {frame_bytes} B, age median {:.0} ms, worst {worst:.0} ms",
        ages_ms.len(),
        ages_ms[ages_ms.len() / 2]
    );
    assert!(ages_ms.len() > 20, "{} frames", ages_ms.len());
    let bound_ms = 2.0 * period.as_secs_f64() * 1e3 + 50.0;
    assert!(
        worst < bound_ms,
        "a frame {worst:.0} ms old (bound {bound_ms} ms)"
    );
    let skipped1 = skipped(api.get("/metrics").await?.json.as_str().unwrap_or_default());
    assert!(skipped1 > skipped0 + 100, "skipped {skipped0} → {skipped1}");
    Ok(())
}

/// `?encoding=binary`: state frames are MessagePack binary frames holding the JSON frame's
/// message (decoded here by `rmp-serde` into a generic value, not vguide's types); the hello
/// and events stay JSON text; an unknown encoding is refused naming the field.
#[tokio::test]
async fn binary_frames_carry_the_json_frames_message() -> anyhow::Result<()> {
    use tokio_tungstenite::tungstenite::Message;
    let srv = TestServer::spawn().await?;
    let api = srv.api();
    let s = api.create_session(&json!({ "clock": "manual" })).await?;
    let tick = s.step(123).await?["tick"].as_u64().unwrap();
    let mut bin = s.ws_encoded(50.0, false, "binary").await?;
    let hello = bin.next_of("hello", Duration::from_secs(5)).await?;
    assert_eq!(hello["session"], s.id.as_str());
    let frame = loop {
        match tokio::time::timeout(Duration::from_secs(5), bin.ws.next()).await? {
            Some(Ok(Message::Binary(b))) => break b,
            Some(Ok(Message::Text(t))) => anyhow::bail!("a text frame after the hello: {t}"),
            Some(Ok(_)) => continue,
            other => anyhow::bail!("no binary frame: {other:?}"),
        }
    };
    let from_bin: serde_json::Value = rmp_serde::from_slice(&frame)?;
    let mut text = s.ws(50.0, false).await?;
    let from_json = text.next_of("state", Duration::from_secs(5)).await?;
    let json_len = serde_json::to_vec(&from_json)?.len();
    eprintln!(
        "state frame: {} bytes as MessagePack, {json_len} as JSON",
        frame.len()
    );
    assert_eq!(from_bin["type"], "state");
    assert_eq!(from_bin["state"]["tick"], tick);
    // The same state (the session stands still), but for when it was serialized.
    let (mut a, mut b) = (from_bin, from_json);
    a.as_object_mut().unwrap().remove("server_time_ms");
    b.as_object_mut().unwrap().remove("server_time_ms");
    assert_same(&a, &b, "");
    // Events stay JSON.
    s.mode("guided").await?;
    let ev = bin.next_of("mode_changed", Duration::from_secs(5)).await?;
    assert_eq!(ev["mode"], "guided");
    // An unknown encoding is refused at the upgrade, naming the field.
    let url = format!("{}/api/v1/sessions/{}/ws?encoding=xml", api.base, s.id);
    let r = api.http.get(&url).send().await?;
    assert!(r.status().is_client_error(), "{}", r.status());
    let body: serde_json::Value = r.json().await?;
    assert!(body.to_string().contains("encoding"), "{body}");
    Ok(())
}

/// `a` and `b` are the same JSON, numbers within 1e-12 (JSON parsing may round the last bit).
fn assert_same(a: &serde_json::Value, b: &serde_json::Value, at: &str) {
    use serde_json::Value;
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            let mut kx: Vec<_> = x.keys().collect();
            let mut ky: Vec<_> = y.keys().collect();
            kx.sort();
            ky.sort();
            assert_eq!(kx, ky, "keys at {at}");
            for (k, v) in x {
                assert_same(v, &y[k], &format!("{at}.{k}"));
            }
        }
        (Value::Array(x), Value::Array(y)) => {
            assert_eq!(x.len(), y.len(), "length at {at}");
            for (i, (v, w)) in x.iter().zip(y).enumerate() {
                assert_same(v, w, &format!("{at}[{i}]"));
            }
        }
        (Value::Number(x), Value::Number(y)) => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            assert!(
                (x - y).abs() <= 1e-12 * x.abs().max(1.0),
                "{x} vs {y} at {at}"
            );
        }
        _ => assert_eq!(a, b, "at {at}"),
    }
}
