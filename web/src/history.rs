//! Undo / redo of this viewer's guide edits: version numbers, and where each edit came from.
//!
//! An edit (move, insert, delete, revert) is answered with a new version; the version it
//! replaced goes on the undo stack, or on the redo stack when the edit was an undo. Undo and
//! redo are themselves reverts (`POST …/revert`) to the version on top of their stack.

/// Who asked for a guide edit: the user directly, or the undo / redo buttons.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum EditOrigin {
    #[default]
    User,
    Undo,
    Redo,
}

/// The undo and redo stacks (version numbers of the shown guide).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct History {
    undo: Vec<u32>,
    redo: Vec<u32>,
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

    /// Pops the version to revert to for an undo (the stack gives it up when the request is
    /// sent, whatever the answer).
    pub fn take_undo(&mut self) -> Option<u32> {
        self.undo.pop()
    }

    /// Pops the version to revert to for a redo.
    pub fn take_redo(&mut self) -> Option<u32> {
        self.redo.pop()
    }

    /// The server accepted an edit that replaced version `from`.
    pub fn record(&mut self, from: u32, origin: EditOrigin) {
        match origin {
            EditOrigin::Undo => self.redo.push(from),
            EditOrigin::Redo => self.undo.push(from),
            EditOrigin::User => {
                self.undo.push(from);
                self.redo.clear();
            }
        }
    }

    pub fn clear(&mut self) {
        self.undo.clear();
        self.redo.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn undo_and_redo_walk_back_and_forth_and_a_new_edit_drops_the_redo_stack() {
        let mut h = History::default();
        h.record(1, EditOrigin::User); // v1 → v2
        h.record(2, EditOrigin::User); // v2 → v3
        assert_eq!(h.undo_target(), Some(2));
        assert_eq!(h.take_undo(), Some(2));
        h.record(3, EditOrigin::Undo); // v3 → v4 (= v2's key points)
        assert_eq!((h.undo_target(), h.redo_target()), (Some(1), Some(3)));
        assert_eq!(h.take_redo(), Some(3));
        h.record(4, EditOrigin::Redo); // v4 → v5 (= v3's key points)
        assert_eq!((h.undo_target(), h.redo_target()), (Some(4), None));
        h.take_undo();
        h.record(5, EditOrigin::Undo);
        assert_eq!(h.redo_target(), Some(5));
        h.record(6, EditOrigin::User);
        assert_eq!((h.undo_target(), h.redo_target()), (Some(6), None));
        h.clear();
        assert_eq!(h, History::default());
    }
}
