//! The viewer's one REST client, typed both ways: each method builds its request from
//! `vguide_shared::protocol` types (the URL is built here and nowhere else), and each answer
//! comes back through [`ApiClient::poll`] decoded into an [`ApiReply`] (or a [`Failure`]).
//! The transport is a trait: `ehttp` in the browser (the wasm-only `http` module), a recorder in tests.

#[cfg(target_arch = "wasm32")]
pub mod http;
mod reply;

pub use reply::{ApiReply, Call, Failure, Reply};

use crate::history::EditOrigin;
use serde::Serialize;
use vguide_shared::KeyPoint;
use vguide_shared::protocol::{
    CreateSession, Gains, InsertKeyPoint, ResetRequest, RevertRequest, StartSessionRecording,
};

/// HTTP method of a [`Request`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    Get,
    Post,
    Put,
    Delete,
}

/// A REST call, ready for a transport.
#[derive(Clone, Debug, PartialEq)]
pub struct Request {
    pub method: Method,
    /// Path and query, from the server's origin (`/api/v1/…`).
    pub path: String,
    /// JSON body.
    pub body: Option<Vec<u8>>,
    /// Operator token, sent as `Authorization: Bearer …`.
    pub bearer: Option<String>,
    /// What the answer is for.
    pub call: Call,
}

/// Carries requests to the server and their answers back.
pub trait Transport {
    /// Starts a request; its [`Reply`] comes out of [`Transport::poll`] later.
    fn send(&self, request: Request);
    /// The replies that arrived since the last call.
    fn poll(&self) -> Vec<Reply>;
}

/// The typed REST client.
pub struct ApiClient {
    transport: Box<dyn Transport>,
    /// Operator token of the session, for mutating calls.
    token: Option<String>,
}

impl ApiClient {
    pub fn new(transport: Box<dyn Transport>, token: Option<String>) -> Self {
        Self { transport, token }
    }

    pub fn set_token(&mut self, token: Option<String>) {
        self.token = token;
    }

    /// Decoded answers that arrived since the last call.
    pub fn poll(&self) -> Vec<Result<ApiReply, Failure>> {
        self.transport
            .poll()
            .into_iter()
            .map(Reply::decode)
            .collect()
    }

    fn send(&self, method: Method, path: String, body: Option<Vec<u8>>, auth: bool, call: Call) {
        let bearer = if auth { self.token.clone() } else { None };
        self.transport.send(Request {
            method,
            path,
            body,
            bearer,
            call,
        });
    }

    /// `GET /api/v1/sessions`.
    pub fn list_sessions(&self) {
        self.send(
            Method::Get,
            "/api/v1/sessions".into(),
            None,
            false,
            Call::Sessions,
        );
    }

    /// `POST /api/v1/sessions`.
    pub fn create_session(&self, req: &CreateSession) {
        let path = "/api/v1/sessions".into();
        self.send(Method::Post, path, json(req), false, Call::CreateSession);
    }

    /// `GET /api/v1/scenarios/{name}`.
    pub fn scenario(&self, name: &str) {
        let path = format!("/api/v1/scenarios/{name}");
        self.send(Method::Get, path, None, false, Call::Scenario);
    }

    /// `GET /api/v1/guides/{guide}/versions`.
    pub fn versions(&self, guide: i64) {
        let path = format!("/api/v1/guides/{guide}/versions");
        self.send(Method::Get, path, None, false, Call::Versions);
    }

    /// `PUT /api/v1/guides/{guide}/key_points/{index}?base_version=…`.
    pub fn move_key_point(&self, guide: i64, index: usize, base_version: u32, kp: &KeyPoint) {
        let path = edit_path(guide, &format!("/key_points/{index}"), base_version);
        self.send(Method::Put, path, json(kp), true, edit(base_version));
    }

    /// `POST /api/v1/guides/{guide}/key_points?base_version=…`.
    pub fn insert_key_point(&self, guide: i64, base_version: u32, req: &InsertKeyPoint) {
        let path = edit_path(guide, "/key_points", base_version);
        self.send(Method::Post, path, json(req), true, edit(base_version));
    }

    /// `DELETE /api/v1/guides/{guide}/key_points/{index}?base_version=…`.
    pub fn delete_key_point(&self, guide: i64, index: usize, base_version: u32) {
        let path = edit_path(guide, &format!("/key_points/{index}"), base_version);
        self.send(Method::Delete, path, None, true, edit(base_version));
    }

    /// `POST /api/v1/guides/{guide}/revert?base_version=…`; `origin` says whether this is an
    /// undo, a redo or the user's own revert (the history needs to know).
    pub fn revert(&self, guide: i64, base_version: u32, version: u32, origin: EditOrigin) {
        let path = edit_path(guide, "/revert", base_version);
        let call = Call::GuideEdit {
            from: base_version,
            origin,
        };
        self.send(
            Method::Post,
            path,
            json(&RevertRequest { version }),
            true,
            call,
        );
    }

    /// `GET /api/v1/sessions/{session}`: only whether it exists is read.
    pub fn check_session(&self, session: &str) {
        let path = format!("/api/v1/sessions/{session}");
        self.send(Method::Get, path, None, false, Call::SessionCheck);
    }

    /// `GET /api/v1/guides/{guide}`: the latest version.
    pub fn latest_guide(&self, guide: i64) {
        let path = format!("/api/v1/guides/{guide}");
        self.send(Method::Get, path, None, false, Call::LatestGuide);
    }

    /// `PUT /api/v1/sessions/{session}/gains`.
    pub fn set_gains(&self, session: &str, gains: &Gains) {
        let path = format!("/api/v1/sessions/{session}/gains");
        self.send(Method::Put, path, json(gains), true, Call::SetGains);
    }

    /// `GET {url}`: the robot's visual meshes (`RobotDescription.meshes_url`, a path from the
    /// server's origin given by the server; docs/robots.md "Meshes"), answered as
    /// [`ApiReply::RobotMeshes`] with `fetch`.
    pub fn robot_meshes(&self, url: &str, fetch: u32) {
        let call = Call::RobotMeshes { fetch };
        self.send(Method::Get, url.to_string(), None, false, call);
    }

    /// `POST /api/v1/sessions/{session}/recordings` (docs/recordings.md).
    pub fn start_session_recording(&self, session: &str, req: &StartSessionRecording) {
        let path = format!("/api/v1/sessions/{session}/recordings");
        self.send(Method::Post, path, json(req), true, Call::SessionRecording);
    }

    /// `POST /api/v1/sessions/{session}/recordings/stop`.
    pub fn stop_session_recording(&self, session: &str) {
        let path = format!("/api/v1/sessions/{session}/recordings/stop");
        self.send(Method::Post, path, None, true, Call::SessionRecording);
    }

    /// `POST /api/v1/sessions/{session}/reset`.
    pub fn reset(&self, session: &str, req: &ResetRequest) {
        let path = format!("/api/v1/sessions/{session}/reset");
        self.send(Method::Post, path, json(req), true, Call::Reset);
    }
}

fn edit_path(guide: i64, rest: &str, base_version: u32) -> String {
    format!("/api/v1/guides/{guide}{rest}?base_version={base_version}")
}

/// A user's guide edit based on `base_version`.
fn edit(base_version: u32) -> Call {
    Call::GuideEdit {
        from: base_version,
        origin: EditOrigin::User,
    }
}

fn json(body: &impl Serialize) -> Option<Vec<u8>> {
    // Serializing the protocol's plain structs cannot fail.
    serde_json::to_vec(body).ok()
}

/// A transport that records requests and hands out replies queued by the test.
#[cfg(test)]
pub(crate) mod recorder {
    use super::{Reply, Request, Transport};
    use std::cell::RefCell;
    use std::rc::Rc;

    #[derive(Clone, Default)]
    pub struct Recorder {
        pub sent: Rc<RefCell<Vec<Request>>>,
        pub replies: Rc<RefCell<Vec<Reply>>>,
    }

    impl Transport for Recorder {
        fn send(&self, request: Request) {
            self.sent.borrow_mut().push(request);
        }
        fn poll(&self) -> Vec<Reply> {
            std::mem::take(&mut *self.replies.borrow_mut())
        }
    }

    impl Recorder {
        /// Requests sent so far, as `METHOD path body`.
        pub fn take(&self) -> Vec<String> {
            self.sent
                .borrow_mut()
                .drain(..)
                .map(|r| {
                    let body = r.body.map(|b| String::from_utf8(b).unwrap());
                    format!("{:?} {} {}", r.method, r.path, body.unwrap_or_default())
                        .trim_end()
                        .to_string()
                })
                .collect()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::recorder::Recorder;
    use super::*;

    #[test]
    fn requests_carry_the_protocol_types_and_the_token_only_where_needed() {
        let rec = Recorder::default();
        let api = ApiClient::new(Box::new(rec.clone()), Some("tok".into()));
        let kp = KeyPoint {
            position: [0.5, 0.0, 0.25],
            orientation: [0.0, 1.0, 0.0, 0.0],
        };
        api.list_sessions();
        api.move_key_point(3, 2, 7, &kp);
        api.insert_key_point(
            3,
            8,
            &InsertKeyPoint {
                index: 1,
                key_point: kp,
            },
        );
        api.delete_key_point(3, 1, 9);
        api.revert(3, 10, 4, EditOrigin::Undo);
        api.reset("ab", &ResetRequest::default());
        let calls: Vec<_> = rec
            .sent
            .borrow()
            .iter()
            .map(|r| (r.call, r.bearer.clone()))
            .collect();
        assert_eq!(calls[0], (Call::Sessions, None));
        assert_eq!(
            calls[4],
            (
                Call::GuideEdit {
                    from: 10,
                    origin: EditOrigin::Undo
                },
                Some("tok".into())
            )
        );
        let kp_json = r#"{"position":[0.5,0.0,0.25],"orientation":[0.0,1.0,0.0,0.0]}"#;
        assert_eq!(
            rec.take(),
            [
                "Get /api/v1/sessions".to_string(),
                format!("Put /api/v1/guides/3/key_points/2?base_version=7 {kp_json}"),
                format!(
                    "Post /api/v1/guides/3/key_points?base_version=8 {{\"index\":1,\"key_point\":{kp_json}}}"
                ),
                "Delete /api/v1/guides/3/key_points/1?base_version=9".into(),
                r#"Post /api/v1/guides/3/revert?base_version=10 {"version":4}"#.into(),
                r#"Post /api/v1/sessions/ab/reset {"q":null}"#.into(),
            ]
        );
    }
}
