//! A small Chrome DevTools Protocol client for the browser tests: launches Debian's headless
//! Chromium with a fresh profile, opens a page, evaluates JavaScript, sends real mouse events
//! and takes screenshots.

use anyhow::{Context, Result, bail};
use futures_util::{SinkExt, StreamExt};
use serde_json::{Value, json};
use std::collections::HashMap;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::sync::{mpsc, oneshot};
use tokio_tungstenite::tungstenite::Message;

/// The Chromium binary (Debian's package).
pub const CHROMIUM: &str = "/usr/bin/chromium";

type Pending = Arc<Mutex<HashMap<u64, oneshot::Sender<Value>>>>;

/// A DevTools connection to the browser.
pub struct Cdp {
    tx: mpsc::UnboundedSender<Message>,
    pending: Pending,
    next: AtomicU64,
    /// Console messages and exceptions of the pages (for failure reports).
    pub console: Arc<Mutex<Vec<String>>>,
}

impl Cdp {
    async fn connect(url: &str) -> Result<Arc<Self>> {
        let (ws, _) = tokio_tungstenite::connect_async(url).await?;
        let (mut sink, mut stream) = ws.split();
        let (tx, mut rx) = mpsc::unbounded_channel::<Message>();
        tokio::spawn(async move {
            while let Some(m) = rx.recv().await {
                if sink.send(m).await.is_err() {
                    break;
                }
            }
        });
        let pending: Pending = Arc::default();
        let console: Arc<Mutex<Vec<String>>> = Arc::default();
        let (p, c) = (pending.clone(), console.clone());
        tokio::spawn(async move {
            while let Some(Ok(msg)) = stream.next().await {
                let Message::Text(t) = msg else { continue };
                let Ok(v) = serde_json::from_str::<Value>(&t) else {
                    continue;
                };
                if let Some(id) = v["id"].as_u64() {
                    if let Some(tx) = p.lock().unwrap_or_else(|e| e.into_inner()).remove(&id) {
                        let _ = tx.send(v);
                    }
                } else if let Some(m) = v["method"].as_str() {
                    let text = match m {
                        "Runtime.consoleAPICalled" => Some(format!(
                            "console.{}: {}",
                            v["params"]["type"].as_str().unwrap_or(""),
                            v["params"]["args"]
                                .as_array()
                                .map(|a| a
                                    .iter()
                                    .map(|x| x["value"].to_string())
                                    .collect::<Vec<_>>()
                                    .join(" "))
                                .unwrap_or_default()
                        )),
                        "Runtime.exceptionThrown" => {
                            Some(format!("exception: {}", v["params"]["exceptionDetails"]))
                        }
                        _ => None,
                    };
                    if let Some(t) = text {
                        c.lock().unwrap_or_else(|e| e.into_inner()).push(t);
                    }
                }
            }
        });
        Ok(Arc::new(Self {
            tx,
            pending,
            next: AtomicU64::new(1),
            console,
        }))
    }

    /// Sends a command and waits for its result.
    pub async fn call(&self, method: &str, params: Value, session: Option<&str>) -> Result<Value> {
        let id = self.next.fetch_add(1, Ordering::Relaxed);
        let (tx, rx) = oneshot::channel();
        self.pending
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .insert(id, tx);
        let mut msg = json!({ "id": id, "method": method, "params": params });
        if let Some(s) = session {
            msg["sessionId"] = json!(s);
        }
        self.tx
            .send(Message::Text(msg.to_string().into()))
            .ok()
            .context("CDP connection closed")?;
        let v = tokio::time::timeout(Duration::from_secs(60), rx)
            .await
            .with_context(|| format!("CDP {method} timed out"))??;
        if let Some(e) = v.get("error") {
            bail!("CDP {method}: {e}");
        }
        Ok(v["result"].clone())
    }
}

/// A headless Chromium.
pub struct Browser {
    child: Child,
    _profile: tempfile::TempDir,
    pub cdp: Arc<Cdp>,
}

impl Browser {
    /// Launches Chromium (WebGL2 on SwiftShader) with a fresh profile.
    pub async fn launch() -> Result<Self> {
        Self::launch_with(false).await
    }

    /// Launches Chromium; `webgpu` enables WebGPU on SwiftShader's Vulkan instead of the
    /// WebGL2 fallback.
    pub async fn launch_with(webgpu: bool) -> Result<Self> {
        if !std::path::Path::new(CHROMIUM).exists() {
            bail!(
                "{CHROMIUM} is missing: `cargo xtask test` installs it (apt-get install chromium)"
            );
        }
        let profile = tempfile::tempdir()?;
        let gpu_flags: &[&str] = if webgpu {
            &[
                "--enable-unsafe-webgpu",
                "--enable-features=Vulkan",
                "--use-vulkan=swiftshader",
                "--use-angle=swiftshader",
            ]
        } else {
            &["--disable-gpu"]
        };
        let child = Command::new(CHROMIUM)
            .args(gpu_flags)
            .args([
                "--headless",
                "--no-sandbox",
                "--enable-unsafe-swiftshader",
                "--no-first-run",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                "--disable-quic",
                "--remote-debugging-port=0",
                "--window-size=1280,800",
            ])
            .arg(format!("--user-data-dir={}", profile.path().display()))
            .arg("about:blank")
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .context("starting chromium")?;
        let port_file: PathBuf = profile.path().join("DevToolsActivePort");
        let t0 = Instant::now();
        let text = loop {
            if let Ok(t) = std::fs::read_to_string(&port_file)
                && t.lines().count() >= 2
            {
                break t;
            }
            if t0.elapsed() > Duration::from_secs(30) {
                bail!("chromium did not open its DevTools port");
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        };
        let mut lines = text.lines();
        let port = lines.next().context("port")?.trim().to_string();
        let path = lines.next().context("path")?.trim().to_string();
        let cdp = Cdp::connect(&format!("ws://127.0.0.1:{port}{path}")).await?;
        Ok(Self {
            child,
            _profile: profile,
            cdp,
        })
    }

    /// Opens a page of `width` × `height` CSS px at `url`.
    pub async fn page(&self, url: &str, width: u32, height: u32) -> Result<Page> {
        let t = self
            .cdp
            .call("Target.createTarget", json!({ "url": "about:blank" }), None)
            .await?;
        let target = t["targetId"].as_str().context("targetId")?.to_string();
        let a = self
            .cdp
            .call(
                "Target.attachToTarget",
                json!({ "targetId": target, "flatten": true }),
                None,
            )
            .await?;
        let session = a["sessionId"].as_str().context("sessionId")?.to_string();
        let page = Page {
            cdp: self.cdp.clone(),
            session,
            target,
        };
        page.call("Page.enable", json!({})).await?;
        page.call("Runtime.enable", json!({})).await?;
        page.call(
            "Emulation.setDeviceMetricsOverride",
            json!({ "width": width, "height": height, "deviceScaleFactor": 1, "mobile": false }),
        )
        .await?;
        page.call("Page.navigate", json!({ "url": url })).await?;
        Ok(page)
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// One page (a CDP session attached to a target).
pub struct Page {
    cdp: Arc<Cdp>,
    session: String,
    target: String,
}

impl Page {
    pub async fn call(&self, method: &str, params: Value) -> Result<Value> {
        self.cdp.call(method, params, Some(&self.session)).await
    }

    /// Evaluates a JavaScript expression (promises awaited) and returns its value.
    pub async fn eval(&self, expr: &str) -> Result<Value> {
        let r = self
            .call(
                "Runtime.evaluate",
                json!({ "expression": expr, "returnByValue": true, "awaitPromise": true }),
            )
            .await?;
        if let Some(e) = r.get("exceptionDetails") {
            bail!("JavaScript error in `{expr}`: {e}");
        }
        Ok(r["result"]["value"].clone())
    }

    /// Polls `expr` until it is truthy; returns its value.
    pub async fn wait_for(&self, expr: &str, timeout: Duration) -> Result<Value> {
        let t0 = Instant::now();
        loop {
            let v = self.eval(expr).await.unwrap_or(Value::Null);
            if !(v.is_null() || v == json!(false) || v == json!(0)) {
                return Ok(v);
            }
            if t0.elapsed() > timeout {
                let console = self
                    .cdp
                    .console
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .join("\n");
                bail!("timed out waiting for `{expr}`; page console:\n{console}");
            }
            tokio::time::sleep(Duration::from_millis(25)).await;
        }
    }

    /// A real mouse event (`mousePressed`, `mouseMoved`, `mouseReleased`) at CSS px (x, y).
    pub async fn mouse(&self, kind: &str, x: f64, y: f64, pressed: bool) -> Result<()> {
        self.call(
            "Input.dispatchMouseEvent",
            json!({
                "type": kind, "x": x, "y": y, "button": "left",
                "buttons": if pressed { 1 } else { 0 }, "clickCount": 1,
            }),
        )
        .await?;
        Ok(())
    }

    /// A real mouse event with modifier keys held (CDP bits: 1 alt, 2 ctrl, 4 meta, 8 shift).
    pub async fn mouse_with(
        &self,
        kind: &str,
        x: f64,
        y: f64,
        pressed: bool,
        modifiers: u32,
    ) -> Result<()> {
        self.call(
            "Input.dispatchMouseEvent",
            json!({
                "type": kind, "x": x, "y": y, "button": "left",
                "buttons": if pressed { 1 } else { 0 }, "clickCount": 1,
                "modifiers": modifiers,
            }),
        )
        .await?;
        Ok(())
    }

    /// A mouse wheel turn at (x, y), CSS px (negative `delta_y`: away from the user, zoom in).
    pub async fn wheel(&self, x: f64, y: f64, delta_y: f64) -> Result<()> {
        self.call(
            "Input.dispatchMouseEvent",
            json!({ "type": "mouseWheel", "x": x, "y": y, "deltaX": 0, "deltaY": delta_y }),
        )
        .await?;
        Ok(())
    }

    /// Presses and releases a key (`key` as in `KeyboardEvent.key`, e.g. `" "`, `"Enter"`),
    /// with `modifiers` held (the CDP bits of [`Self::mouse_with`]).
    pub async fn key(&self, key: &str, code: &str, key_code: u32, modifiers: u32) -> Result<()> {
        let text = if key.chars().count() == 1 { key } else { "" };
        for kind in ["keyDown", "keyUp"] {
            let mut p = json!({
                "type": kind, "key": key, "code": code, "modifiers": modifiers,
                "windowsVirtualKeyCode": key_code, "nativeVirtualKeyCode": key_code,
            });
            if kind == "keyDown" && !text.is_empty() {
                p["text"] = json!(text);
            }
            self.call("Input.dispatchKeyEvent", p).await?;
            tokio::time::sleep(Duration::from_millis(30)).await;
        }
        Ok(())
    }

    /// Press at `from`, move in `steps` to `to` (`pause` between moves), release.
    pub async fn drag(
        &self,
        from: (f64, f64),
        to: (f64, f64),
        steps: usize,
        pause: Duration,
    ) -> Result<()> {
        self.mouse("mouseMoved", from.0, from.1, false).await?;
        tokio::time::sleep(pause).await;
        self.mouse("mousePressed", from.0, from.1, true).await?;
        tokio::time::sleep(pause).await;
        for k in 1..=steps {
            let u = k as f64 / steps as f64;
            self.mouse(
                "mouseMoved",
                from.0 + (to.0 - from.0) * u,
                from.1 + (to.1 - from.1) * u,
                true,
            )
            .await?;
            tokio::time::sleep(pause).await;
        }
        self.mouse("mouseReleased", to.0, to.1, false).await?;
        Ok(())
    }

    /// The centre of the viewer's named control (`vguideStatus.controls[name]`, CSS px), once
    /// the viewer shows it.
    pub async fn control(&self, name: &str) -> Result<(f64, f64)> {
        let v = self
            .wait_for(
                &format!("window.vguideStatus && vguideStatus.controls[{name:?}]"),
                Duration::from_secs(20),
            )
            .await?;
        let r: [f64; 4] = std::array::from_fn(|i| v[i].as_f64().unwrap_or(f64::NAN));
        Ok((r[0] + r[2] / 2.0, r[1] + r[3] / 2.0))
    }

    /// Clicks the viewer's named control with real mouse events.
    pub async fn click_control(&self, name: &str) -> Result<()> {
        let (x, y) = self.control(name).await?;
        self.mouse("mouseMoved", x, y, false).await?;
        tokio::time::sleep(Duration::from_millis(150)).await;
        self.mouse("mousePressed", x, y, true).await?;
        tokio::time::sleep(Duration::from_millis(120)).await;
        self.mouse("mouseReleased", x, y, false).await?;
        tokio::time::sleep(Duration::from_millis(300)).await;
        Ok(())
    }

    /// Clicks the viewer's key point `index` (`vguideStatus.key_points_px`) until the viewer
    /// selects it (software-rendered frames are slow, and the first click can land while the
    /// camera is still framing the guide); returns where it was clicked, CSS px.
    pub async fn select_key_point(&self, index: usize) -> Result<[f64; 2]> {
        let mut last_err = None;
        for _ in 0..3 {
            let st = self.eval("window.vguideStatus || null").await?;
            let kp: [f64; 2] =
                std::array::from_fn(|i| st["key_points_px"][index][i].as_f64().unwrap_or(f64::NAN));
            self.drag((kp[0], kp[1]), (kp[0], kp[1]), 1, Duration::from_millis(50))
                .await?;
            match self
                .wait_for(
                    &format!("vguideStatus.selected === {index}"),
                    Duration::from_secs(5),
                )
                .await
            {
                Ok(_) => return Ok(kp),
                Err(e) => last_err = Some(e),
            }
        }
        Err(last_err.unwrap_or_else(|| anyhow::anyhow!("key point {index} was not selected")))
    }

    /// A PNG screenshot of the viewport.
    pub async fn screenshot(&self) -> Result<Vec<u8>> {
        use base64_decode as b64;
        let r = self
            .call("Page.captureScreenshot", json!({ "format": "png" }))
            .await?;
        b64(r["data"].as_str().context("screenshot data")?)
    }

    /// Closes the page.
    pub async fn close(self) -> Result<()> {
        self.cdp
            .call(
                "Target.closeTarget",
                json!({ "targetId": self.target }),
                None,
            )
            .await?;
        Ok(())
    }

    /// The page console so far.
    pub fn console(&self) -> String {
        self.cdp
            .console
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .join("\n")
    }
}

/// Standard base64 (the screenshot encoding).
pub fn base64_decode(s: &str) -> Result<Vec<u8>> {
    let val = |c: u8| -> Option<u32> {
        Some(match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' => 62,
            b'/' => 63,
            _ => return None,
        } as u32)
    };
    let bytes: Vec<u8> = s
        .bytes()
        .filter(|c| !c.is_ascii_whitespace() && *c != b'=')
        .collect();
    let mut out = Vec::with_capacity(bytes.len() * 3 / 4);
    for chunk in bytes.chunks(4) {
        let mut acc = 0u32;
        for (i, &c) in chunk.iter().enumerate() {
            acc |= val(c).context("invalid base64")? << (18 - 6 * i);
        }
        let n = chunk.len();
        out.push((acc >> 16) as u8);
        if n > 2 {
            out.push((acc >> 8) as u8);
        }
        if n > 3 {
            out.push(acc as u8);
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    #[test]
    fn base64_roundtrip_of_known_strings() {
        assert_eq!(super::base64_decode("aGVsbG8=").unwrap(), b"hello");
        assert_eq!(
            super::base64_decode("aGVsbG8gd29ybGQ=").unwrap(),
            b"hello world"
        );
        assert_eq!(super::base64_decode("YWI=").unwrap(), b"ab");
    }
}
