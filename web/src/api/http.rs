//! The browser's transport for the REST client: `ehttp` (the page's `fetch`), answers passed
//! back through a channel that `ApiClient::poll` drains in `App::logic`.

use super::{Method, Reply, Request, Transport};
use eframe::egui;
use std::sync::mpsc;

pub struct HttpTransport {
    /// `http(s)://host:port` of the server (the page's origin).
    origin: String,
    tx: mpsc::Sender<Reply>,
    rx: mpsc::Receiver<Reply>,
    /// Repainted when an answer arrives.
    ctx: egui::Context,
}

impl HttpTransport {
    pub fn new(origin: String, ctx: egui::Context) -> Self {
        let (tx, rx) = mpsc::channel();
        Self {
            origin,
            tx,
            rx,
            ctx,
        }
    }
}

impl Transport for HttpTransport {
    fn send(&self, request: Request) {
        let method = match request.method {
            Method::Get => ehttp::Method::GET,
            Method::Post => ehttp::Method::POST,
            Method::Put => ehttp::Method::PUT,
            Method::Delete => ehttp::Method::DELETE,
        };
        let url = format!("{}{}", self.origin, request.path);
        let mut req = ehttp::Request::new(method, url, &[("Accept", request.call.accept())]);
        if let Some(body) = request.body {
            req.body = body;
            req.headers.insert("Content-Type", "application/json");
        }
        if let Some(t) = &request.bearer {
            req.headers.insert("Authorization", format!("Bearer {t}"));
        }
        let call = request.call;
        let tx = self.tx.clone();
        let ctx = self.ctx.clone();
        ehttp::fetch(req, move |r| {
            let reply = match r {
                Ok(resp) => Reply {
                    call,
                    status: resp.status,
                    body: Ok(resp.bytes),
                },
                Err(e) => Reply {
                    call,
                    status: 0,
                    body: Err(e),
                },
            };
            let _ = tx.send(reply);
            ctx.request_repaint();
        });
    }

    fn poll(&self) -> Vec<Reply> {
        self.rx.try_iter().collect()
    }
}
