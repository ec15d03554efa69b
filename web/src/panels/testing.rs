//! Runs panels headless (an egui context without a window) and clicks on widgets by their
//! label, for unit tests of the actions they return.

use crate::action::Action;
use egui::{Event, Modifiers, PointerButton, Pos2, RawInput, Rect, Shape, vec2};

#[derive(Default)]
pub struct Harness {
    ctx: egui::Context,
    /// Text drawn in the last frame, with its rectangle.
    texts: Vec<(String, Rect)>,
}

impl Harness {
    pub fn new() -> Self {
        Self::default()
    }

    fn frame(
        &mut self,
        events: Vec<Event>,
        ui_fn: &mut dyn FnMut(&mut egui::Ui) -> Vec<Action>,
    ) -> Vec<Action> {
        let input = RawInput {
            screen_rect: Some(Rect::from_min_size(Pos2::ZERO, vec2(800.0, 1200.0))),
            events,
            ..Default::default()
        };
        let mut actions = Vec::new();
        let mut out = self.ctx.run_ui(input, |ui| actions.extend(ui_fn(ui)));
        // No renderer takes the font atlas.
        out.textures_delta.clear();
        self.texts.clear();
        for clipped in out.shapes {
            collect_texts(&clipped.shape, &mut self.texts);
        }
        actions
    }

    /// Draws two frames (egui lays some widgets out over two); returns the actions.
    pub fn run(&mut self, mut ui_fn: impl FnMut(&mut egui::Ui) -> Vec<Action>) -> Vec<Action> {
        let mut actions = self.frame(Vec::new(), &mut ui_fn);
        actions.extend(self.frame(Vec::new(), &mut ui_fn));
        actions
    }

    /// Clicks the widget labelled `label` (drawn by the last [`Self::run`]); returns the
    /// actions of the frames that handle the click.
    pub fn click(
        &mut self,
        label: &str,
        mut ui_fn: impl FnMut(&mut egui::Ui) -> Vec<Action>,
    ) -> Vec<Action> {
        let Some(&(_, rect)) = self.texts.iter().find(|(t, _)| t == label) else {
            panic!("no {label:?} among {:?}", self.texts());
        };
        let pos = rect.center();
        let button = |pressed| Event::PointerButton {
            pos,
            button: PointerButton::Primary,
            pressed,
            modifiers: Modifiers::NONE,
        };
        let mut actions = self.frame(vec![Event::PointerMoved(pos)], &mut ui_fn);
        actions.extend(self.frame(vec![button(true)], &mut ui_fn));
        actions.extend(self.frame(vec![button(false)], &mut ui_fn));
        actions.extend(self.frame(Vec::new(), &mut ui_fn));
        actions
    }

    /// Runs a frame with `events`, then one without; returns the actions of both.
    pub fn events(
        &mut self,
        events: Vec<Event>,
        mut ui_fn: impl FnMut(&mut egui::Ui) -> Vec<Action>,
    ) -> Vec<Action> {
        let mut actions = self.frame(events, &mut ui_fn);
        actions.extend(self.frame(Vec::new(), &mut ui_fn));
        actions
    }

    /// A key press.
    pub fn key(key: egui::Key) -> Event {
        Event::Key {
            key,
            physical_key: None,
            pressed: true,
            repeat: false,
            modifiers: Modifiers::NONE,
        }
    }

    /// The harness's egui context (for the controls registry).
    pub fn ctx(&self) -> &egui::Context {
        &self.ctx
    }

    /// The texts drawn in the last frame.
    pub fn texts(&self) -> Vec<String> {
        self.texts.iter().map(|(t, _)| t.clone()).collect()
    }
}

fn collect_texts(shape: &Shape, out: &mut Vec<(String, Rect)>) {
    match shape {
        Shape::Text(t) => out.push((t.galley.text().to_string(), t.visual_bounding_rect())),
        Shape::Vec(shapes) => {
            for s in shapes {
                collect_texts(s, out);
            }
        }
        _ => {}
    }
}
