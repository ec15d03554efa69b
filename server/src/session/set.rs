//! A session's guide set (docs/blending.md): several guide versions blended in the real-time
//! core, each with its own virtual mechanism.

use super::{BuiltGuide, Session, SessionError, Teach};
use crate::rt::Command;
use crate::storage::{StoredGuideSet, StoredMember};
use vguide_shared::protocol::{BlendParams, ClusterOutcome, GuideRef, MAX_GUIDES, ServerMessage};

/// One guide of a session's set.
#[derive(Clone, Debug)]
pub struct SetMember {
    pub guide: BuiltGuide,
    /// Follow the guide's new versions (attached without a pinned version).
    pub follow: bool,
}

/// The guides a session follows at once and how they are blended.
#[derive(Clone, Debug)]
pub struct GuideSetState {
    /// 1 to [`MAX_GUIDES`], in the order of the request.
    pub members: Vec<SetMember>,
    pub params: BlendParams,
    /// The library the set was attached from: a demonstration the viewer finishes is
    /// clustered into it.
    pub library: Option<i64>,
}

impl GuideSetState {
    /// The `guide_set_changed` message that shows this set.
    pub fn message(&self) -> ServerMessage {
        ServerMessage::GuideSetChanged {
            guides: self
                .members
                .iter()
                .map(|m| (*m.guide.version).clone())
                .collect(),
            params: self.params,
            library: self.library,
        }
    }

    /// The set as a session summary stores it.
    pub fn stored(&self) -> StoredGuideSet {
        StoredGuideSet {
            members: self
                .members
                .iter()
                .map(|m| StoredMember {
                    id: m.guide.version.id,
                    version: m.guide.version.version,
                    follow: m.follow,
                })
                .collect(),
            params: self.params,
            library: self.library,
        }
    }

    /// The member that is guide `id`.
    pub fn member(&self, id: i64) -> Option<&SetMember> {
        self.members.iter().find(|m| m.guide.version.id == id)
    }
}

impl Session {
    /// Attaches a guide set in place of the session's guide or set. The first guide is the
    /// followed one until the weights say otherwise.
    pub fn attach_set(&self, teach: &mut Teach, set: GuideSetState) -> Result<(), SessionError> {
        self.send_set(&set)?;
        let first = set.members.first().map(|m| m.guide.clone());
        teach.follow_latest = false;
        self.show_set(&set);
        self.refresh_metrics(first.as_ref());
        teach.guide = first;
        teach.set = Some(set);
        Ok(())
    }

    /// Sends the set to the core: slot i of the core is member i, so a member's new version
    /// hot-swaps that slot only and the weights carry over.
    fn send_set(&self, set: &GuideSetState) -> Result<(), SessionError> {
        let mut guides = [const { None }; MAX_GUIDES];
        for (slot, m) in guides.iter_mut().zip(&set.members) {
            *slot = Some(m.guide.active.clone());
        }
        self.send(Command::SetGuides {
            guides,
            params: set.params,
        })
    }

    /// What frames and WebSocket clients see of a new set.
    fn show_set(&self, set: &GuideSetState) {
        {
            let mut v = self.views.lock().unwrap_or_else(|p| p.into_inner());
            v.follow_latest = false;
            v.guide = set.members.first().map(|m| m.guide.active.guide);
            v.stored_set = Some(set.stored());
        }
        let _ = self.events.send(set.message());
    }

    /// Puts `v` into the set: a new version of a member replaces it (with `followers_only`,
    /// only a following member and only for a newer version); another guide joins the set
    /// while it has room. Returns whether the set took it.
    pub fn swap_into_set(
        &self,
        teach: &mut Teach,
        v: BuiltGuide,
        followers_only: bool,
    ) -> Result<bool, SessionError> {
        let Some(set) = teach.set.as_mut() else {
            return Ok(false);
        };
        let full = set.members.len() >= MAX_GUIDES;
        match set
            .members
            .iter_mut()
            .find(|m| m.guide.version.id == v.version.id)
        {
            Some(m)
                if followers_only && !(m.follow && m.guide.version.version < v.version.version) =>
            {
                return Ok(false);
            }
            Some(m) => m.guide = v.clone(),
            None if followers_only || full => return Ok(false),
            None => set.members.push(SetMember {
                guide: v.clone(),
                follow: true,
            }),
        }
        let set = set.clone();
        self.send_set(&set)?;
        self.show_set(&set);
        if teach
            .guide
            .as_ref()
            .is_some_and(|g| g.version.id == v.version.id)
        {
            self.refresh_metrics(Some(&v));
            teach.guide = Some(v);
        }
        teach.set = Some(set);
        Ok(true)
    }

    /// Tells the session's clients how a demonstration finished into a library was clustered.
    pub fn publish_clustered(&self, guide: GuideRef, cluster: ClusterOutcome) {
        // No client connected is not an error.
        let _ = self
            .events
            .send(ServerMessage::Clustered { guide, cluster });
    }

    /// Whether guide `id` is the session's guide or one of its set.
    pub fn uses_guide(&self, id: i64) -> bool {
        let v = self.views.lock().unwrap_or_else(|p| p.into_inner());
        v.guide.is_some_and(|g| g.id == id)
            || v.stored_set
                .as_ref()
                .is_some_and(|set| set.members.iter().any(|m| m.id == id))
    }

    /// The session's set as its summary stores it (none without a set).
    pub fn stored_set(&self) -> Option<StoredGuideSet> {
        self.views
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .stored_set
            .clone()
    }
}
