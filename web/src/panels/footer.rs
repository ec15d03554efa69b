//! The last status messages (connection, mode changes, faults, refused edits), newest first.

use crate::action::Action;
use std::collections::VecDeque;

pub fn show(ui: &mut egui::Ui, messages: &VecDeque<String>) -> Vec<Action> {
    for m in messages.iter().rev() {
        ui.small(m);
    }
    Vec::new()
}
