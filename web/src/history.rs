//! Undo / redo of the shown guide: version numbers, and where each change came from.
//!
//! Every new version of the shown guide that the viewer sees — an edit of this viewer, a
//! revert, a teaching finish (phase 2, a refinement), another client's edit — puts the version
//! it replaced on the undo stack, so that undo always goes back to the version shown just
//! before the latest change. Undo and redo are themselves reverts (`POST …/revert`) to the
//! version on top of their stack; the stacks change only when the server has answered with
//! the new version (a refused undo keeps its target), recognised by its change
//! (`reverted to v…`) whether it arrives as the REST answer or the WebSocket event first.

use vguide_shared::protocol::{Change, GuideVersion};

/// Who asked for a guide edit: the user directly, or the undo / redo buttons.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum EditOrigin {
    #[default]
    User,
    Undo,
    Redo,
}

/// An undo or redo sent and not answered yet.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Pending {
    origin: EditOrigin,
    /// The version the revert is based on.
    from: u32,
    /// The version it reverts to.
    target: u32,
}

/// The undo and redo stacks (version numbers of the shown guide).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct History {
    undo: Vec<u32>,
    redo: Vec<u32>,
    pending: Option<Pending>,
}

impl History {
    /// The version an undo would revert to.
    pub fn undo_target(&self) -> Option<u32> {
        self.undo.last().copied()
    }

    /// The version a redo would revert to.
    pub fn redo_target(&self) -> Option<u32> {
        self.redo.last().copied()
    }

    /// An undo or redo is on its way (the buttons wait for its answer).
    pub fn busy(&self) -> bool {
        self.pending.is_some()
    }

    /// An undo (or redo) based on version `from` was sent: it reverts to the top of its
    /// stack, which stays there until the server answers. Returns the target.
    pub fn begin(&mut self, origin: EditOrigin, from: u32) -> Option<u32> {
        let target = match origin {
            EditOrigin::Undo => self.undo_target()?,
            EditOrigin::Redo => self.redo_target()?,
            EditOrigin::User => return None,
        };
        self.pending = Some(Pending {
            origin,
            from,
            target,
        });
        Some(target)
    }

    /// The undo or redo in flight was refused: nothing changes.
    pub fn failed(&mut self) {
        self.pending = None;
    }

    /// Version `from` of the shown guide was replaced by `new`.
    pub fn observe(&mut self, from: u32, new: &GuideVersion) {
        let origin = match self.pending {
            Some(p)
                if p.from == from
                    && new.change
                        == (Change::Reverted {
                            to_version: p.target,
                        }) =>
            {
                self.pending = None;
                p.origin
            }
            _ => EditOrigin::User,
        };
        match origin {
            EditOrigin::Undo => {
                self.undo.pop();
                self.redo.push(from);
            }
            EditOrigin::Redo => {
                self.redo.pop();
                self.undo.push(from);
            }
            EditOrigin::User => {
                self.undo.push(from);
                self.redo.clear();
            }
        }
    }

    pub fn clear(&mut self) {
        *self = Self::default();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::fixtures;

    fn v(version: u32, change: Change) -> GuideVersion {
        GuideVersion {
            change,
            ..fixtures::version(version, 0.0)
        }
    }

    fn reverted(version: u32, to_version: u32) -> GuideVersion {
        v(version, Change::Reverted { to_version })
    }

    fn moved(version: u32) -> GuideVersion {
        v(version, Change::KeyPointMoved { index: 0 })
    }

    #[test]
    fn undo_and_redo_walk_back_and_forth_and_a_new_edit_drops_the_redo_stack() {
        let mut h = History::default();
        h.observe(1, &moved(2));
        h.observe(2, &moved(3));
        assert_eq!(h.begin(EditOrigin::Undo, 3), Some(2));
        assert!(h.busy());
        h.observe(3, &reverted(4, 2));
        assert!(!h.busy());
        assert_eq!((h.undo_target(), h.redo_target()), (Some(1), Some(3)));
        assert_eq!(h.begin(EditOrigin::Redo, 4), Some(3));
        h.observe(4, &reverted(5, 3));
        assert_eq!((h.undo_target(), h.redo_target()), (Some(4), None));
        h.begin(EditOrigin::Undo, 5);
        h.observe(5, &reverted(6, 4));
        assert_eq!(h.redo_target(), Some(5));
        h.observe(6, &moved(7));
        assert_eq!((h.undo_target(), h.redo_target()), (Some(6), None));
        h.clear();
        assert_eq!(h, History::default());
    }

    /// The new user's session: v16 = revert to v2 (version list), v17 = a refinement
    /// (teaching finish). Undo must go back to v16, not to v15.
    #[test]
    fn undo_after_a_revert_and_a_refinement_goes_to_the_version_before_the_refinement() {
        let mut h = History::default();
        h.observe(15, &reverted(16, 2));
        let refined = v(
            17,
            Change::Refined {
                first_replaced: 3,
                last_replaced: 7,
                portion_points: 40,
                alpha_1: 3.0,
                alpha_2: 3.0,
            },
        );
        h.observe(16, &refined);
        assert_eq!(h.begin(EditOrigin::Undo, 17), Some(16));
        h.observe(17, &reverted(18, 16));
        assert_eq!((h.undo_target(), h.redo_target()), (Some(15), Some(17)));
    }

    #[test]
    fn a_refused_undo_keeps_its_target() {
        let mut h = History::default();
        h.observe(1, &moved(2));
        assert_eq!(h.begin(EditOrigin::Undo, 2), Some(1));
        h.failed();
        assert_eq!((h.undo_target(), h.busy()), (Some(1), false));
        // Someone else's edit while an undo is in flight is an ordinary change.
        assert_eq!(h.begin(EditOrigin::Undo, 2), Some(1));
        h.observe(2, &moved(3));
        assert_eq!(h.undo_target(), Some(2));
        assert!(h.busy());
    }
}
