//! Named screen rectangles of the controls (buttons, table cells, view buttons), published
//! as `vguideStatus.controls` so that browser tests aim their clicks the way a person looks
//! at the screen, and asserted not to move (a control that moves under the pointer gets the
//! wrong click). Panels mark their controls as they draw them; the app takes the map after
//! each frame.

use std::collections::BTreeMap;

/// The controls of one frame, by name.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Controls(pub BTreeMap<String, egui::Rect>);

fn id() -> egui::Id {
    egui::Id::unique("vguide-controls")
}

/// Records where control `name` is (its response's rectangle); returns the response.
pub fn mark(ui: &egui::Ui, name: impl Into<String>, response: egui::Response) -> egui::Response {
    let rect = response.rect;
    ui.ctx().data_mut(|d| {
        d.get_temp_mut_or_default::<Controls>(id())
            .0
            .insert(name.into(), rect);
    });
    response
}

/// The controls marked since the last call (and forgets them).
pub fn take(ctx: &egui::Context) -> Controls {
    ctx.data_mut(|d| d.remove_temp::<Controls>(id()))
        .unwrap_or_default()
}
