//! Pointer input on the 3D view: press (pick a key point, grab the tool or one of its
//! rotation rings, start an orbit or a pan), drag (orbit, pan, move or turn the hand), release
//! (deselect on a click, let go of the tool, commit a gizmo edit), Esc and the wheel. Plain
//! Rust over a [`PointerInput`] snapshot, so it is unit-tested; the gizmo itself is in
//! `gizmo.rs`.

use super::View3d;
use super::picking::{Pick, pick};
use super::rotate_handle::RotateGrab;
use super::tool_drag::{self, Constraint, HandGrab};
use crate::action::Action;
use crate::model::Model;
use nalgebra::Vector3;
use vguide_shared::KeyPoint;
use vguide_shared::protocol::{ClientMessage, HandPose};
use vguide_shared::quat;

/// Hand poses are sent at most this often, s (the WebSocket's rate limit is 200 messages/s).
const HAND_PERIOD_S: f64 = 1.0 / 60.0;
/// A press and release closer than this is a click, points.
const CLICK_SLOP_PX: f32 = 3.0;

/// What is being dragged.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum Drag {
    #[default]
    None,
    Orbit,
    Pan,
    /// The tool: the operator's hand follows the cursor.
    Hand(HandGrab),
    /// A rotation ring of the tool: the hand turns about its axis.
    Rotate(RotateGrab),
    /// The gizmo of the selected key point.
    Gizmo,
}

impl Drag {
    /// The name in `vguideStatus.drag`.
    pub fn name(&self) -> &'static str {
        match self {
            Self::None => "none",
            Self::Orbit => "orbit",
            Self::Pan => "pan",
            Self::Hand(_) => "hand",
            Self::Rotate(_) => "rotate",
            Self::Gizmo => "gizmo",
        }
    }
}

/// The pointer and keys over the 3D view in one frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PointerInput {
    /// Hover (or else interaction) position, points.
    pub pos: Option<(f32, f32)>,
    /// The pointer is over the view.
    pub hovered: bool,
    /// The view is being dragged (the pointer may have left it).
    pub dragged: bool,
    pub primary_pressed: bool,
    pub primary_down: bool,
    pub secondary_pressed: bool,
    pub any_down: bool,
    /// Pointer motion since the last frame, points.
    pub delta: (f32, f32),
    pub shift: bool,
    /// Ctrl, alt or ⌘ (the horizontal-plane constraint of a tool drag).
    pub ctrl_or_alt: bool,
    pub escape: bool,
    /// Smoothed wheel scroll, points.
    pub scroll_y: f32,
}

impl PointerInput {
    /// Reads egui's input for the view's `response`.
    pub fn read(ui: &egui::Ui, response: &egui::Response) -> Self {
        ui.ctx().input(|i| {
            let p = &i.pointer;
            let m = i.modifiers;
            Self {
                pos: p.hover_pos().or(p.interact_pos()).map(|q| (q.x, q.y)),
                hovered: response.hovered(),
                dragged: response.dragged(),
                primary_pressed: p.primary_pressed(),
                primary_down: p.primary_down(),
                secondary_pressed: p.secondary_pressed(),
                any_down: p.any_down(),
                delta: (p.delta().x, p.delta().y),
                shift: m.shift,
                ctrl_or_alt: m.ctrl || m.alt || m.command || m.mac_cmd,
                escape: i.key_pressed(egui::Key::Escape),
                scroll_y: i.smooth_scroll_delta.y,
            }
        })
    }
}

impl View3d {
    /// The gizmo moved the selected key point `index` to `key_point`: preview it, and commit
    /// it on release.
    pub fn gizmo_moved(&mut self, index: usize, key_point: KeyPoint) -> Action {
        self.drag = Drag::Gizmo;
        self.editing = Some((index, key_point));
        Action::PreviewKeyPoint { index, key_point }
    }

    /// Everything but the gizmo; `gizmo_hot` when the pointer is on the gizmo (the gizmo
    /// takes the press).
    pub fn handle_input(
        &mut self,
        input: &PointerInput,
        gizmo_hot: bool,
        model: &Model,
        now_s: f64,
    ) -> Vec<Action> {
        let mut actions = Vec::new();
        let idle = self.drag == Drag::None;
        if input.primary_pressed && input.hovered && idle && !gizmo_hot {
            self.press(input, model, &mut actions);
        }
        if input.secondary_pressed && input.hovered && self.drag == Drag::None {
            self.drag = Drag::Pan;
        }
        self.follow(input, now_s, &mut actions);
        if input.escape {
            self.deselect(&mut actions);
        }
        if !input.any_down && self.drag != Drag::None {
            self.release(input, &mut actions);
        }
        if input.hovered && input.scroll_y != 0.0 {
            self.camera.zoom(input.scroll_y);
        }
        actions
    }

    fn deselect(&mut self, actions: &mut Vec<Action>) {
        self.editing = None;
        actions.push(Action::Select(None));
    }

    fn press(&mut self, input: &PointerInput, model: &Model, actions: &mut Vec<Action>) {
        let p = input.pos.unwrap_or((0.0, 0.0));
        let control = model.controls_enabled();
        let tool = model.state.as_ref().map(|s| s.tool);
        let ring = self
            .rings
            .as_ref()
            .filter(|_| control)
            .and_then(|r| r.pick(p));
        match pick(p, &self.key_points_px, self.tool_px, control) {
            Pick::Tool => {
                if let Some(tool) = tool {
                    let c = Constraint::from_modifiers(input.shift, input.ctrl_or_alt);
                    let grab = tool_drag::grab(
                        &self.camera,
                        &self.viewport(),
                        tool.p(),
                        p,
                        c,
                        tool.orientation,
                    );
                    self.last_hand_m = Some(tool.p());
                    // The first hand pose goes out in this frame.
                    self.last_hand_sent_s = f64::NEG_INFINITY;
                    self.drag = Drag::Hand(grab);
                }
            }
            Pick::KeyPoint(i)
                if ring.is_none_or(|(_, d)| {
                    let k = self.key_points_px[i];
                    (k.0 - p.0).hypot(k.1 - p.1) <= d
                }) =>
            {
                self.editing = None;
                actions.push(Action::Select(Some(i)));
            }
            _ if ring.is_some() => {
                if let (Some((i, _)), Some(rings), Some(tool)) = (ring, &self.rings, tool) {
                    let grab = RotateGrab::new(&self.camera, rings, i, &tool, p);
                    self.last_hand_sent_s = f64::NEG_INFINITY;
                    self.drag = Drag::Rotate(grab);
                }
            }
            Pick::KeyPoint(i) => {
                self.editing = None;
                actions.push(Action::Select(Some(i)));
            }
            Pick::Background if input.shift => self.drag = Drag::Pan,
            Pick::Background => {
                self.drag = Drag::Orbit;
                self.press_pos = Some(p);
            }
        }
    }

    /// Sends the hand pose unless one went out less than [`HAND_PERIOD_S`] ago.
    fn send_hand(
        &mut self,
        now_s: f64,
        position: Vector3<f64>,
        orientation: [f64; 4],
        actions: &mut Vec<Action>,
    ) {
        if now_s - self.last_hand_sent_s > HAND_PERIOD_S {
            self.last_hand_sent_s = now_s;
            self.last_hand_m = Some(position);
            actions.push(Action::Send(ClientMessage::Hand {
                hand_pose: HandPose {
                    position: position.into(),
                    orientation: Some(orientation),
                },
            }));
        }
    }

    /// Follows a drag in progress.
    fn follow(&mut self, input: &PointerInput, now_s: f64, actions: &mut Vec<Action>) {
        let (dx, dy) = input.delta;
        match self.drag {
            Drag::Orbit if input.primary_down => self.camera.orbit(dx, dy),
            Drag::Pan if input.any_down => self.camera.pan(dx, dy, self.rect.height()),
            Drag::Hand(mut grab) if input.primary_down => {
                let Some(pos) = input.pos else { return };
                let wanted = Constraint::from_modifiers(input.shift, input.ctrl_or_alt);
                if wanted != grab.constraint {
                    // A modifier was pressed or released: continue from where the hand is.
                    let at = self.last_hand_m.unwrap_or(grab.anchor_m);
                    grab = tool_drag::grab(
                        &self.camera,
                        &self.viewport(),
                        at,
                        pos,
                        wanted,
                        grab.orientation,
                    );
                    self.drag = Drag::Hand(grab);
                }
                if let Some(hand_m) =
                    tool_drag::hand_position(&self.camera, &self.viewport(), &grab, pos)
                {
                    self.send_hand(now_s, hand_m, grab.orientation, actions);
                }
            }
            Drag::Rotate(mut grab) if input.primary_down => {
                let Some(pos) = input.pos else { return };
                let q = grab.follow(pos);
                self.drag = Drag::Rotate(grab);
                self.send_hand(now_s, grab.start.p(), quat::to_wxyz(&q), actions);
            }
            _ => {}
        }
    }

    fn release(&mut self, input: &PointerInput, actions: &mut Vec<Action>) {
        match self.drag {
            // A click (no drag) on the background deselects.
            Drag::Orbit => {
                if let (Some(a), Some(b)) = (self.press_pos.take(), input.pos)
                    && (a.0 - b.0).hypot(a.1 - b.1) < CLICK_SLOP_PX
                {
                    self.deselect(actions);
                }
            }
            Drag::Hand(_) | Drag::Rotate(_) => {
                self.last_hand_m = None;
                actions.push(Action::Send(ClientMessage::Release));
            }
            Drag::Gizmo => {
                if let Some((index, key_point)) = self.editing.take() {
                    actions.push(Action::MoveKeyPoint { index, key_point });
                }
            }
            Drag::None | Drag::Pan => {}
        }
        self.drag = Drag::None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::fixtures;
    use nalgebra::Vector3;

    fn view(model: &Model) -> View3d {
        let mut v = View3d::default();
        v.set_rect(egui::Rect::from_min_size(
            egui::Pos2::ZERO,
            egui::vec2(800.0, 600.0),
        ));
        v.locate(model);
        v
    }

    fn press(at: (f32, f32)) -> PointerInput {
        PointerInput {
            pos: Some(at),
            hovered: true,
            primary_pressed: true,
            primary_down: true,
            any_down: true,
            ..Default::default()
        }
    }

    fn held(at: (f32, f32), delta: (f32, f32)) -> PointerInput {
        PointerInput {
            primary_pressed: false,
            delta,
            ..press(at)
        }
    }

    fn released(at: (f32, f32)) -> PointerInput {
        PointerInput {
            pos: Some(at),
            hovered: true,
            ..Default::default()
        }
    }

    #[test]
    fn a_click_on_a_key_point_selects_it_and_a_click_on_the_background_deselects() {
        let m = fixtures::operator();
        let mut v = view(&m);
        let kp = v.key_points_px[2];
        assert_eq!(
            v.handle_input(&press(kp), false, &m, 0.0),
            [Action::Select(Some(2))]
        );
        assert!(v.handle_input(&released(kp), false, &m, 0.1).is_empty());
        let bg = (790.0, 590.0);
        assert!(v.handle_input(&press(bg), false, &m, 0.2).is_empty());
        assert_eq!(v.drag, Drag::Orbit);
        assert_eq!(
            v.handle_input(&released(bg), false, &m, 0.3),
            [Action::Select(None)]
        );
        // An orbit that moved does not deselect, and turns the camera.
        let yaw = v.camera.yaw_rad;
        v.handle_input(&press(bg), false, &m, 0.4);
        v.handle_input(&held((700.0, 590.0), (-90.0, 0.0)), false, &m, 0.5);
        assert!(
            v.handle_input(&released((700.0, 590.0)), false, &m, 0.6)
                .is_empty()
        );
        assert!(v.camera.yaw_rad > yaw);
        // The gizmo takes the press.
        assert!(v.handle_input(&press(kp), true, &m, 0.7).is_empty());
        assert_eq!(v.drag, Drag::None);
    }

    #[test]
    fn dragging_the_tool_moves_the_hand_at_a_bounded_rate_and_releases_it() {
        let m = fixtures::operator();
        let mut v = view(&m);
        let tool = v.tool_px.unwrap();
        assert!(
            v.key_points_px
                .iter()
                .all(|k| (k.0 - tool.0).hypot(k.1 - tool.1) > 30.0)
        );
        let hand_at = |a: &[Action]| match a {
            [Action::Send(ClientMessage::Hand { hand_pose })] => Vector3::from(hand_pose.position),
            _ => panic!("{a:?}"),
        };
        // The press grabs the tool: the hand starts on it.
        let tool_m = Vector3::new(0.45, 0.1, 0.3);
        let a = v.handle_input(&press(tool), false, &m, 1.0);
        assert!((hand_at(&a) - tool_m).norm() < 1e-9);
        assert_eq!(v.drag.name(), "hand");
        // Within 1/60 s of the last pose: nothing sent.
        let to = (tool.0 + 40.0, tool.1);
        assert!(
            v.handle_input(&held(to, (40.0, 0.0)), false, &m, 1.01)
                .is_empty()
        );
        let a = v.handle_input(&held(to, (0.0, 0.0)), false, &m, 1.03);
        assert!((hand_at(&a) - tool_m).norm() > 0.01);
        let a = v.handle_input(&released(to), false, &m, 1.1);
        assert_eq!(a, [Action::Send(ClientMessage::Release)]);
        // An observer's press on the tool orbits.
        let mut observer = fixtures::operator();
        observer.can_control = false;
        let mut v = view(&observer);
        v.handle_input(&press(tool), false, &observer, 2.0);
        assert_eq!(v.drag, Drag::Orbit);
    }

    #[test]
    fn a_gizmo_drag_previews_and_commits_one_edit_on_release_and_esc_deselects() {
        let m = fixtures::operator();
        let mut v = view(&m);
        let mut kp = m.guide.as_ref().unwrap().version.key_points[1];
        kp.position[2] += 0.02;
        let preview = v.gizmo_moved(1, kp);
        assert_eq!(
            preview,
            Action::PreviewKeyPoint {
                index: 1,
                key_point: kp
            }
        );
        let a = v.handle_input(&released((10.0, 10.0)), false, &m, 0.0);
        assert_eq!(
            a,
            [Action::MoveKeyPoint {
                index: 1,
                key_point: kp
            }]
        );
        assert_eq!(v.drag, Drag::None);
        let esc = PointerInput {
            escape: true,
            ..Default::default()
        };
        assert_eq!(v.handle_input(&esc, false, &m, 0.1), [Action::Select(None)]);
    }

    #[test]
    fn modifiers_constrain_the_hand_and_switching_them_mid_drag_does_not_jump() {
        let m = fixtures::operator();
        let mut v = view(&m);
        let tool = v.tool_px.unwrap();
        let hand_at = |a: &[Action]| match a {
            [Action::Send(ClientMessage::Hand { hand_pose })] => {
                assert_eq!(hand_pose.orientation, Some([0.0, 1.0, 0.0, 0.0]));
                Vector3::from(hand_pose.position)
            }
            _ => panic!("{a:?}"),
        };
        let shift = |i: PointerInput| PointerInput { shift: true, ..i };
        let ctrl = |i: PointerInput| PointerInput {
            ctrl_or_alt: true,
            ..i
        };
        let p0 = hand_at(&v.handle_input(&shift(press(tool)), false, &m, 1.0));
        let to = (tool.0 + 30.0, tool.1 - 50.0);
        let up = hand_at(&v.handle_input(&shift(held(to, (30.0, -50.0))), false, &m, 1.1));
        assert!((up.x - p0.x).abs() < 1e-9 && (up.y - p0.y).abs() < 1e-9 && up.z > p0.z + 0.01);
        // Ctrl from here: the same cursor position keeps the hand where it is, then it moves
        // at that height.
        let same = hand_at(&v.handle_input(&ctrl(held(to, (0.0, 0.0))), false, &m, 1.2));
        assert!((same - up).norm() < 1e-9, "{same} vs {up}");
        let to2 = (to.0 + 40.0, to.1 + 20.0);
        let across = hand_at(&v.handle_input(&ctrl(held(to2, (40.0, 20.0))), false, &m, 1.3));
        assert!((across.z - up.z).abs() < 1e-9 && (across - up).norm() > 0.02);
        assert_eq!(v.hand_constraint(), Some(Constraint::Horizontal));
        let a = v.handle_input(&released(to2), false, &m, 1.4);
        assert_eq!(a, [Action::Send(ClientMessage::Release)]);
        assert_eq!(v.hand_constraint(), None);
    }

    #[test]
    fn a_ring_drag_turns_the_hand_about_the_tool_axis_and_holds_its_position() {
        let m = fixtures::operator();
        let mut v = view(&m);
        let rings = v.rings.clone().expect("rings around the tool");
        let grab = rings.rings[0].grab_px;
        // The press takes hold of the tool as it is.
        let a = v.handle_input(&press(grab), false, &m, 1.0);
        let [Action::Send(ClientMessage::Hand { hand_pose })] = a.as_slice() else {
            panic!("{a:?}");
        };
        assert_eq!(hand_pose.orientation, Some([0.0, 1.0, 0.0, 0.0]));
        assert_eq!(v.drag.name(), "rotate");
        let c = rings.center_px;
        let (gx, gy) = (grab.0 - c.0, grab.1 - c.1);
        // A quarter turn around the centre on screen.
        let to = (c.0 - gy * 2.0, c.1 + gx * 2.0);
        let a = v.handle_input(&held(to, (0.0, 0.0)), false, &m, 1.1);
        let [Action::Send(ClientMessage::Hand { hand_pose })] = a.as_slice() else {
            panic!("{a:?}");
        };
        assert_eq!(hand_pose.position, [0.45, 0.1, 0.3]);
        let q = quat::from_wxyz(hand_pose.orientation.unwrap());
        let turned = quat::angle_between(&q, &quat::from_wxyz([0.0, 1.0, 0.0, 0.0]));
        assert!(
            (turned.to_degrees() - 90.0).abs() < 0.5,
            "{}",
            turned.to_degrees()
        );
        let a = v.handle_input(&released(to), false, &m, 1.2);
        assert_eq!(a, [Action::Send(ClientMessage::Release)]);
        // Observers have no rings.
        let mut observer = fixtures::operator();
        observer.can_control = false;
        assert!(view(&observer).rings.is_none());
    }
}
