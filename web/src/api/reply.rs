//! Answers of the REST client, decoded into `vguide_shared::protocol` types.

use crate::history::EditOrigin;
use serde::de::DeserializeOwned;
use std::fmt;
use vguide_shared::protocol::{
    ErrorReply, GuideVersion, Scenario, SessionCreated, SessionInfo, VersionSummary,
};
use vguide_shared::robot_mesh::RobotMeshes;

/// What a request was for: how to decode its answer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Call {
    Sessions,
    CreateSession,
    Scenario,
    Versions,
    /// A guide mutation based on version `from`: the answer is the new version.
    GuideEdit {
        from: u32,
        origin: EditOrigin,
    },
    SetGains,
    Reset,
    /// Start or stop the session's MCAP recording (the state frames show it).
    SessionRecording,
    /// `GET /sessions/{id}` while disconnected: does the session still exist?
    SessionCheck,
    /// The latest version of a guide (to resolve a 409).
    LatestGuide,
    /// The robot's visual meshes (binary, docs/robots.md "Meshes"); `fetch` tells the
    /// answer to the app's latest request from an older one.
    RobotMeshes {
        fetch: u32,
    },
}

impl Call {
    /// Short name for error messages.
    pub fn name(self) -> &'static str {
        match self {
            Self::Sessions => "sessions",
            Self::CreateSession => "create session",
            Self::Scenario => "scenario",
            Self::Versions => "versions",
            Self::GuideEdit { .. } => "edit",
            Self::SetGains | Self::Reset => "session",
            Self::SessionRecording => "session recording",
            Self::SessionCheck => "session check",
            Self::LatestGuide => "guide",
            Self::RobotMeshes { .. } => "robot meshes",
        }
    }

    /// The media type asked for (`Accept`).
    pub fn accept(self) -> &'static str {
        match self {
            Self::RobotMeshes { .. } => "application/octet-stream",
            _ => "application/json",
        }
    }
}

/// A raw answer from the transport: HTTP status (0 when the request failed before one) and
/// body bytes, or the transport's error.
#[derive(Clone, Debug, PartialEq)]
pub struct Reply {
    pub call: Call,
    pub status: u16,
    pub body: Result<Vec<u8>, String>,
}

/// A decoded successful answer.
#[allow(clippy::large_enum_variant)] // consumed at once, never stored
#[derive(Clone, Debug, PartialEq)]
pub enum ApiReply {
    Sessions(Vec<SessionInfo>),
    SessionCreated(SessionCreated),
    Scenario(Scenario),
    Versions(Vec<VersionSummary>),
    /// The new version of a guide edit that replaced version `from`.
    GuideEdited {
        from: u32,
        origin: EditOrigin,
        version: GuideVersion,
    },
    /// The latest version of a guide.
    LatestGuide(GuideVersion),
    /// The robot's meshes, decoded, answering request `fetch`.
    RobotMeshes {
        fetch: u32,
        meshes: RobotMeshes,
    },
    /// A call whose answer the viewer does not read (it shows in the state frames).
    Done(Call),
}

/// A refused or failed call.
#[derive(Clone, Debug, PartialEq)]
pub struct Failure {
    pub call: Call,
    pub status: u16,
    pub message: String,
}

impl fmt::Display for Failure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} ({}): {}",
            self.call.name(),
            self.status,
            self.message
        )
    }
}

impl Reply {
    pub fn decode(self) -> Result<ApiReply, Failure> {
        let fail = |message: String| Failure {
            call: self.call,
            status: self.status,
            message,
        };
        let body = self.body.as_deref().map_err(|e| fail(e.clone()))?;
        if !(200..300).contains(&self.status) {
            return Err(fail(error_message(body)));
        }
        let read = |what| fail(format!("unreadable answer ({what})"));
        Ok(match self.call {
            Call::Sessions => ApiReply::Sessions(parse(body).map_err(read)?),
            Call::CreateSession => ApiReply::SessionCreated(parse(body).map_err(read)?),
            Call::Scenario => ApiReply::Scenario(parse(body).map_err(read)?),
            Call::Versions => ApiReply::Versions(parse(body).map_err(read)?),
            Call::GuideEdit { from, origin } => ApiReply::GuideEdited {
                from,
                origin,
                version: parse(body).map_err(read)?,
            },
            Call::LatestGuide => ApiReply::LatestGuide(parse(body).map_err(read)?),
            Call::RobotMeshes { fetch } => ApiReply::RobotMeshes {
                fetch,
                meshes: RobotMeshes::decode(body)
                    .map_err(|e| fail(format!("unreadable meshes ({e})")))?,
            },
            call @ (Call::SetGains | Call::Reset | Call::SessionCheck | Call::SessionRecording) => {
                ApiReply::Done(call)
            }
        })
    }
}

fn parse<T: DeserializeOwned>(body: &[u8]) -> Result<T, String> {
    serde_json::from_slice(body).map_err(|e| e.to_string())
}

/// The `error.message` of an error body, else the body as text.
fn error_message(body: &[u8]) -> String {
    match parse::<ErrorReply>(body) {
        Ok(e) => e.error.message,
        Err(_) if body.is_empty() => "(no body)".into(),
        Err(_) => String::from_utf8_lossy(body).into_owned(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reply(call: Call, status: u16, body: &str) -> Reply {
        Reply {
            call,
            status,
            body: Ok(body.as_bytes().to_vec()),
        }
    }

    #[test]
    fn session_rows_decode_from_the_servers_wire_format() {
        let body = r#"[{"id":"ab12","clock":"realtime","mode":"guided","guide":{"id":3,"version":2},"tick":42,"scenario":"contour"},
                       {"id":"cd34","clock":"manual","mode":"free","guide":null,"tick":0,"scenario":null}]"#;
        let Ok(ApiReply::Sessions(rows)) = reply(Call::Sessions, 200, body).decode() else {
            panic!("not decoded");
        };
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[0].guide.map(|g| g.version), Some(2));
        assert_eq!(rows[0].scenario.as_deref(), Some("contour"));
        assert!(rows[1].guide.is_none());
    }

    #[test]
    fn errors_show_the_servers_message_and_undecodable_answers_fail() {
        let edit = Call::GuideEdit {
            from: 3,
            origin: EditOrigin::User,
        };
        let body = r#"{"error":{"code":"stale_version","message":"base_version 3 is not the latest (4)","details":{"field":"base_version"}}}"#;
        let f = reply(edit, 409, body).decode().unwrap_err();
        assert_eq!(
            f.to_string(),
            "edit (409): base_version 3 is not the latest (4)"
        );
        let f = reply(Call::Reset, 502, "Bad Gateway").decode().unwrap_err();
        assert_eq!(f.to_string(), "session (502): Bad Gateway");
        let f = reply(edit, 201, "{}").decode().unwrap_err();
        assert!(f.message.starts_with("unreadable answer"), "{f}");
        let lost = Reply {
            call: Call::Versions,
            status: 0,
            body: Err("connection refused".into()),
        };
        assert_eq!(
            lost.decode().unwrap_err().to_string(),
            "versions (0): connection refused"
        );
        assert_eq!(
            reply(Call::SetGains, 200, "").decode(),
            Ok(ApiReply::Done(Call::SetGains))
        );
    }

    #[test]
    fn robot_meshes_decode_from_their_binary_and_a_bad_one_says_why() {
        use vguide_shared::robot_mesh::MeshPart;
        let meshes = RobotMeshes {
            parts: vec![MeshPart {
                link: 1,
                rgba: [0.5, 0.5, 0.5, 1.0],
                positions: vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
                triangles: vec![[0, 1, 2]],
            }],
        };
        let call = Call::RobotMeshes { fetch: 4 };
        assert_eq!(call.accept(), "application/octet-stream");
        assert_eq!(Call::Sessions.accept(), "application/json");
        let ok = Reply {
            call,
            status: 200,
            body: Ok(meshes.encode()),
        };
        assert_eq!(ok.decode(), Ok(ApiReply::RobotMeshes { fetch: 4, meshes }));
        let f = reply(call, 200, "VGRM").decode().unwrap_err();
        assert_eq!(
            f.to_string(),
            "robot meshes (200): unreadable meshes (truncated at byte 4)"
        );
        let f = reply(
            call,
            404,
            r#"{"error":{"code":"not_found","message":"no meshes"}}"#,
        )
        .decode()
        .unwrap_err();
        assert_eq!(f.to_string(), "robot meshes (404): no meshes");
    }
}
