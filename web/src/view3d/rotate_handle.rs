//! The hand's rotation handle: three rings around the tool centre point, each perpendicular
//! to one of the tool's axes (x red, y green, z blue). Dragging a ring turns the hand about
//! that axis by the angle the cursor sweeps around the TCP on screen (the angle only, not the
//! distance: moving farther out gives finer control), and the hand holds the tool's position
//! meanwhile. The orientation goes to the server's hand model with the position (the spring
//! pulls the tool's orientation too), which is how phase 2 (`guided_translation`) is taught
//! in the browser.

use crate::camera::{OrbitCamera, Viewport};
use nalgebra::{Unit, UnitQuaternion, Vector3};
use vguide_shared::KeyPoint;
use vguide_shared::quat::{self, Quat};

/// Ring radius on screen, points.
pub const RING_RADIUS_PX: f32 = 48.0;
/// A ring is picked within this distance of its curve, points.
pub const RING_PICK_PX: f32 = 7.0;
const SEGMENTS: usize = 48;
/// Names of the rings, by tool axis.
pub const AXIS_NAMES: [&str; 3] = ["x", "y", "z"];

/// One ring on screen.
#[derive(Clone, Debug, PartialEq)]
pub struct Ring {
    /// The tool axis it turns about, world, unit.
    pub axis: Vector3<f64>,
    /// The ring's points on screen, and whether each is on the camera's side of the TCP.
    pub points_px: Vec<((f32, f32), bool)>,
    /// A good place to grab it: on the ring, away from the other rings and key points.
    pub grab_px: (f32, f32),
}

/// The three rings around the tool.
#[derive(Clone, Debug, PartialEq)]
pub struct Rings {
    pub center_px: (f32, f32),
    pub rings: Vec<Ring>,
}

fn dist((ax, ay): (f32, f32), (bx, by): (f32, f32)) -> f32 {
    (ax - bx).hypot(ay - by)
}

/// Distance from `p` to the segment `a`–`b`, points.
fn segment_distance(p: (f32, f32), a: (f32, f32), b: (f32, f32)) -> f32 {
    let (abx, aby) = (b.0 - a.0, b.1 - a.1);
    let len2 = abx * abx + aby * aby;
    let u = if len2 > 0.0 {
        (((p.0 - a.0) * abx + (p.1 - a.1) * aby) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    dist(p, (a.0 + abx * u, a.1 + aby * u))
}

impl Ring {
    /// Distance from `p` to the ring's curve, points.
    pub fn distance(&self, p: (f32, f32)) -> f32 {
        let n = self.points_px.len();
        (0..n)
            .map(|i| segment_distance(p, self.points_px[i].0, self.points_px[(i + 1) % n].0))
            .fold(f32::INFINITY, f32::min)
    }
}

/// The rings around `tool` (none if the TCP is behind the camera). `avoid_px`: key points
/// on screen, kept away from the grab points.
pub fn rings(
    camera: &OrbitCamera,
    vp: &Viewport,
    tool: &KeyPoint,
    avoid_px: &[(f32, f32)],
) -> Option<Rings> {
    let p = tool.p();
    let center_px = camera.project(&p, vp)?;
    let radius_m = RING_RADIUS_PX as f64 / camera.points_per_m(&p, vp);
    let to_camera = (camera.eye() - p).normalize();
    let q = tool.q();
    let mut rings: Vec<Ring> = (0..3)
        .map(|i| {
            let axis = quat::rotate(&q, &Vector3::ith(i, 1.0));
            let u = quat::rotate(&q, &Vector3::ith((i + 1) % 3, 1.0));
            let w = axis.cross(&u);
            let points_px = (0..SEGMENTS)
                .filter_map(|k| {
                    let t = std::f64::consts::TAU * k as f64 / SEGMENTS as f64;
                    let d = u * t.cos() + w * t.sin();
                    let front = d.dot(&to_camera) >= 0.0;
                    camera.project(&(p + d * radius_m), vp).map(|s| (s, front))
                })
                .collect();
            Ring {
                axis,
                points_px,
                grab_px: center_px,
            }
        })
        .collect();
    // Grab points: on the camera's side, at least 60 % of the radius out, as far as possible
    // from the other rings and from key points.
    for i in 0..rings.len() {
        let score = |s: (f32, f32)| -> f32 {
            let others = (0..rings.len())
                .filter(|&j| j != i)
                .map(|j| rings[j].distance(s))
                .fold(f32::INFINITY, f32::min);
            let keys = avoid_px
                .iter()
                .map(|&k| dist(k, s))
                .fold(f32::INFINITY, f32::min);
            others.min(keys * 0.5)
        };
        let best = rings[i]
            .points_px
            .iter()
            .filter(|(s, front)| *front && dist(*s, center_px) > 0.6 * RING_RADIUS_PX)
            .map(|(s, _)| (*s, score(*s)))
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .or_else(|| {
                rings[i]
                    .points_px
                    .iter()
                    .map(|(s, _)| (*s, dist(*s, center_px)))
                    .max_by(|a, b| a.1.total_cmp(&b.1))
            });
        if let Some((s, _)) = best {
            rings[i].grab_px = s;
        }
    }
    Some(Rings { center_px, rings })
}

impl Rings {
    /// The ring under `p` and its distance, if one is within [`RING_PICK_PX`].
    pub fn pick(&self, p: (f32, f32)) -> Option<(usize, f32)> {
        self.rings
            .iter()
            .enumerate()
            .map(|(i, r)| (i, r.distance(p)))
            .filter(|(_, d)| *d < RING_PICK_PX)
            .min_by(|a, b| a.1.total_cmp(&b.1))
    }
}

/// A ring drag in progress.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RotateGrab {
    /// Which tool axis (0 = x, 1 = y, 2 = z).
    pub ring: usize,
    /// The axis, world, unit (fixed at the press).
    pub axis: Vector3<f64>,
    /// +1 when the axis points towards the camera (a counter-clockwise sweep on screen is
    /// then a positive rotation), −1 otherwise.
    pub sign: f64,
    pub center_px: (f32, f32),
    /// The tool's pose at the press: the hand holds its position and turns its orientation.
    pub start: KeyPoint,
    /// Screen angle of the cursor in the last frame, rad.
    last_angle: f64,
    /// Angle swept since the press, rad (unwrapped: several turns add up).
    pub swept_rad: f64,
}

/// Counter-clockwise screen angle of `p` around `c` (y points down on screen), rad.
fn screen_angle(c: (f32, f32), p: (f32, f32)) -> f64 {
    (-(p.1 - c.1) as f64).atan2((p.0 - c.0) as f64)
}

impl RotateGrab {
    /// Grabs ring `ring` of `rings` around `tool` with the cursor at `pos_px`.
    pub fn new(
        camera: &OrbitCamera,
        rings: &Rings,
        ring: usize,
        tool: &KeyPoint,
        pos_px: (f32, f32),
    ) -> Self {
        let axis = rings.rings[ring].axis;
        let to_camera = camera.eye() - tool.p();
        Self {
            ring,
            axis,
            sign: if axis.dot(&to_camera) >= 0.0 {
                1.0
            } else {
                -1.0
            },
            center_px: rings.center_px,
            start: *tool,
            last_angle: screen_angle(rings.center_px, pos_px),
            swept_rad: 0.0,
        }
    }

    /// Follows the cursor to `pos_px`; returns the hand's orientation.
    pub fn follow(&mut self, pos_px: (f32, f32)) -> Quat {
        if dist(pos_px, self.center_px) > 2.0 {
            let a = screen_angle(self.center_px, pos_px);
            let mut d = a - self.last_angle;
            d -= std::f64::consts::TAU * (d / std::f64::consts::TAU).round();
            self.swept_rad += d;
            self.last_angle = a;
        }
        self.orientation()
    }

    /// The rotation about the axis so far, rad.
    pub fn angle_rad(&self) -> f64 {
        self.swept_rad * self.sign
    }

    /// The start orientation turned by [`Self::angle_rad`] about the (world) axis.
    pub fn orientation(&self) -> Quat {
        let r = UnitQuaternion::from_axis_angle(&Unit::new_normalize(self.axis), self.angle_rad());
        let q = r * UnitQuaternion::from_quaternion(self.start.q());
        *q.quaternion()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn setup() -> (OrbitCamera, Viewport, KeyPoint) {
        let vp = Viewport {
            x: 0.0,
            y: 0.0,
            w: 800.0,
            h: 600.0,
        };
        let tool = KeyPoint {
            position: [0.45, 0.1, 0.3],
            orientation: [0.0, 1.0, 0.0, 0.0],
        };
        (OrbitCamera::default(), vp, tool)
    }

    #[test]
    fn rings_surround_the_tool_at_their_screen_radius_and_are_picked_at_their_grab_points() {
        let (cam, vp, tool) = setup();
        let r = rings(&cam, &vp, &tool, &[]).unwrap();
        assert_eq!(r.rings.len(), 3);
        for (i, ring) in r.rings.iter().enumerate() {
            let far = ring
                .points_px
                .iter()
                .map(|(s, _)| dist(*s, r.center_px))
                .fold(0.0, f32::max);
            assert!((far - RING_RADIUS_PX).abs() < 0.1 * RING_RADIUS_PX, "{far}");
            assert_eq!(r.pick(ring.grab_px).map(|p| p.0), Some(i));
            assert!(dist(ring.grab_px, r.center_px) > 0.6 * RING_RADIUS_PX);
        }
        assert_eq!(r.pick(r.center_px), None);
        // A key point next to a grab point pushes it elsewhere.
        let g = r.rings[2].grab_px;
        let r2 = rings(&cam, &vp, &tool, &[g]).unwrap();
        assert!(dist(r2.rings[2].grab_px, g) > 10.0);
    }

    #[test]
    fn a_sweep_around_the_tool_turns_the_hand_about_the_rings_axis() {
        let (cam, vp, tool) = setup();
        let r = rings(&cam, &vp, &tool, &[]).unwrap();
        let c = r.center_px;
        for ring in 0..3 {
            let start = r.rings[ring].grab_px;
            let mut g = RotateGrab::new(&cam, &r, ring, &tool, start);
            // Sweep 30° counter-clockwise on screen, ending twice as far out.
            let a0 = screen_angle(c, start);
            let mut q = tool.q();
            for k in 1..=10 {
                let a = a0 + 30f64.to_radians() * k as f64 / 10.0;
                let rad = RING_RADIUS_PX as f64 * (1.0 + k as f64 / 10.0);
                q = g.follow((c.0 + (rad * a.cos()) as f32, c.1 - (rad * a.sin()) as f32));
            }
            assert!((g.swept_rad.to_degrees() - 30.0).abs() < 0.01);
            let turned = quat::angle_between(&tool.q(), &q).to_degrees();
            assert!((turned - 30.0).abs() < 0.01, "{turned}");
            // About the ring's axis: the axis itself does not move.
            let axis_after = quat::rotate(&q, &Vector3::ith(ring, 1.0));
            assert!((axis_after - r.rings[ring].axis).norm() < 1e-9);
            // Counter-clockwise on screen is positive about an axis that faces the camera.
            let faces = r.rings[ring].axis.dot(&(cam.eye() - tool.p())) > 0.0;
            assert_eq!(g.angle_rad() > 0.0, faces);
        }
    }
}
