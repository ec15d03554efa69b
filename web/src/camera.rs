//! Orbit / pan / zoom camera around a target, z up (REP-103), with the projections the
//! renderer (wgpu, depth in [0, 1]) and the gizmo (OpenGL, depth in [−1, 1]) need.

use nalgebra::{Matrix4, Point3, Vector3, Vector4};

/// A viewport in screen points: origin (top-left) and size.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Viewport {
    pub x: f32,
    pub y: f32,
    pub w: f32,
    pub h: f32,
}

impl Viewport {
    pub fn aspect(&self) -> f64 {
        (self.w.max(1.0) / self.h.max(1.0)) as f64
    }
}

/// Orbit speed, rad per point of mouse motion: a 200-point drag turns the view 46°.
pub const ORBIT_RAD_PER_POINT: f64 = 0.004;
/// Highest pitch, rad (just short of straight down, where `look_at` loses its up vector).
pub const PITCH_MAX_RAD: f64 = 1.55;
/// Lowest pitch, rad: slightly below the target's horizon at most.
pub const PITCH_MIN_RAD: f64 = -0.35;
/// The eye stays at least this high above the floor, m.
pub const EYE_MIN_Z_M: f64 = 0.03;

/// The standard views of the view buttons.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ViewPreset {
    /// From above, the robot at the bottom of the screen.
    Top,
    /// From in front of the robot (from +x), looking back at it.
    Front,
    /// From the robot's right (from −y).
    Side,
    /// The initial view.
    Reset,
}

impl ViewPreset {
    pub const ALL: [Self; 4] = [Self::Top, Self::Front, Self::Side, Self::Reset];

    pub fn name(self) -> &'static str {
        match self {
            Self::Top => "top",
            Self::Front => "front",
            Self::Side => "side",
            Self::Reset => "reset",
        }
    }
}

/// Camera orbiting `target` at `distance_m`, yaw about world z, pitch above the xy plane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OrbitCamera {
    pub target: Vector3<f64>,
    pub yaw_rad: f64,
    pub pitch_rad: f64,
    pub distance_m: f64,
    pub fov_y_rad: f64,
    pub near_m: f64,
    pub far_m: f64,
}

impl Default for OrbitCamera {
    fn default() -> Self {
        Self {
            // In front of the arm, looking back at it and at the work area.
            target: Vector3::new(0.42, 0.08, 0.22),
            yaw_rad: 0.55,
            pitch_rad: 0.5,
            distance_m: 1.35,
            fov_y_rad: 0.8,
            near_m: 0.02,
            far_m: 20.0,
        }
    }
}

impl OrbitCamera {
    /// Eye position, world.
    pub fn eye(&self) -> Vector3<f64> {
        let (sy, cy) = self.yaw_rad.sin_cos();
        let (sp, cp) = self.pitch_rad.sin_cos();
        self.target + Vector3::new(cp * cy, cp * sy, sp) * self.distance_m
    }

    /// view_from_world (right-handed, camera looks down its −z, world z up).
    pub fn view(&self) -> Matrix4<f64> {
        Matrix4::look_at_rh(
            &Point3::from(self.eye()),
            &Point3::from(self.target),
            &Vector3::z(),
        )
    }

    /// clip_from_view with depth in [0, 1] (wgpu / WebGPU).
    pub fn projection_wgpu(&self, aspect: f64) -> Matrix4<f64> {
        let f = 1.0 / (self.fov_y_rad / 2.0).tan();
        let (n, fr) = (self.near_m, self.far_m);
        Matrix4::new(
            f / aspect,
            0.0,
            0.0,
            0.0,
            0.0,
            f,
            0.0,
            0.0,
            0.0,
            0.0,
            fr / (n - fr),
            n * fr / (n - fr),
            0.0,
            0.0,
            -1.0,
            0.0,
        )
    }

    /// clip_from_view with depth in [−1, 1] (OpenGL; transform-gizmo's convention).
    pub fn projection_gl(&self, aspect: f64) -> Matrix4<f64> {
        Matrix4::new_perspective(aspect, self.fov_y_rad, self.near_m, self.far_m)
    }

    /// Screen position (points) of a world point, if it is in front of the camera.
    pub fn project(&self, p: &Vector3<f64>, vp: &Viewport) -> Option<(f32, f32)> {
        let clip = self.projection_gl(vp.aspect()) * self.view() * Vector4::new(p.x, p.y, p.z, 1.0);
        if clip.w <= 1e-9 {
            return None;
        }
        let ndc = clip.xyz() / clip.w;
        Some((
            vp.x + ((ndc.x + 1.0) * 0.5) as f32 * vp.w,
            vp.y + ((1.0 - ndc.y) * 0.5) as f32 * vp.h,
        ))
    }

    /// World ray (origin, unit direction) through a screen position (points).
    pub fn ray(&self, sx: f32, sy: f32, vp: &Viewport) -> (Vector3<f64>, Vector3<f64>) {
        let x = ((sx - vp.x) / vp.w.max(1.0)) as f64 * 2.0 - 1.0;
        let y = 1.0 - ((sy - vp.y) / vp.h.max(1.0)) as f64 * 2.0;
        let inv = (self.projection_gl(vp.aspect()) * self.view())
            .try_inverse()
            .unwrap_or_else(Matrix4::identity);
        let unproject = |z: f64| {
            let w = inv * Vector4::new(x, y, z, 1.0);
            w.xyz() / w.w
        };
        let a = unproject(-1.0);
        let b = unproject(1.0);
        (self.eye(), (b - a).normalize())
    }

    /// Orbit by a mouse drag of (dx, dy) points ([`ORBIT_RAD_PER_POINT`]); the pitch stays
    /// within its limits and the eye above the floor.
    pub fn orbit(&mut self, dx: f32, dy: f32) {
        self.yaw_rad -= dx as f64 * ORBIT_RAD_PER_POINT;
        self.pitch_rad += dy as f64 * ORBIT_RAD_PER_POINT;
        self.limit_pitch();
    }

    /// The lowest pitch at which the eye is [`EYE_MIN_Z_M`] above the floor (and not below
    /// [`PITCH_MIN_RAD`]).
    pub fn min_pitch(&self) -> f64 {
        let s = ((EYE_MIN_Z_M - self.target.z) / self.distance_m.max(1e-6)).clamp(-1.0, 1.0);
        s.asin().clamp(PITCH_MIN_RAD, PITCH_MAX_RAD)
    }

    fn limit_pitch(&mut self) {
        self.pitch_rad = self.pitch_rad.clamp(self.min_pitch(), PITCH_MAX_RAD);
    }

    /// Goes to a standard view around `work_m` (the work area: the scenario's board, else
    /// the guide, else the default target).
    pub fn preset(&mut self, view: ViewPreset, work_m: Vector3<f64>) {
        let (yaw, pitch, distance) = match view {
            ViewPreset::Top => (std::f64::consts::PI, PITCH_MAX_RAD, 0.9),
            ViewPreset::Front => (0.0, 0.12, 0.9),
            ViewPreset::Side => (-std::f64::consts::FRAC_PI_2, 0.12, 0.9),
            ViewPreset::Reset => {
                *self = Self::default();
                return;
            }
        };
        self.target = work_m;
        self.yaw_rad = yaw;
        self.pitch_rad = pitch;
        self.distance_m = distance;
        self.limit_pitch();
    }

    /// Pan the target in the view plane by a drag of (dx, dy) points in a viewport `h` high.
    pub fn pan(&mut self, dx: f32, dy: f32, h: f32) {
        let per_point = 2.0 * self.distance_m * (self.fov_y_rad / 2.0).tan() / h.max(1.0) as f64;
        let fwd = (self.target - self.eye()).normalize();
        let right = fwd.cross(&Vector3::z()).normalize();
        let up = right.cross(&fwd);
        self.target += (-right * dx as f64 + up * dy as f64) * per_point;
        self.target.z = self.target.z.max(0.0);
        self.limit_pitch();
    }

    /// Zoom by a scroll of `scroll` points (positive: closer).
    pub fn zoom(&mut self, scroll: f32) {
        self.distance_m = (self.distance_m * (-(scroll as f64) * 0.002).exp()).clamp(0.1, 10.0);
        self.limit_pitch();
    }

    /// Points per metre at the depth of `p` (for handles of a constant screen size).
    pub fn points_per_m(&self, p: &Vector3<f64>, vp: &Viewport) -> f64 {
        let depth = (p - self.eye()).dot(&(self.target - self.eye()).normalize());
        vp.h as f64 / (2.0 * depth.max(self.near_m) * (self.fov_y_rad / 2.0).tan())
    }
}

/// Intersection of a ray with the plane through `p0` with normal `n`.
pub fn ray_plane(
    origin: &Vector3<f64>,
    dir: &Vector3<f64>,
    p0: &Vector3<f64>,
    n: &Vector3<f64>,
) -> Option<Vector3<f64>> {
    let denom = dir.dot(n);
    if denom.abs() < 1e-9 {
        return None;
    }
    let t = (p0 - origin).dot(n) / denom;
    (t > 0.0).then(|| origin + dir * t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn projecting_the_target_hits_the_centre_and_rays_come_back() {
        let cam = OrbitCamera::default();
        let vp = Viewport {
            x: 10.0,
            y: 20.0,
            w: 800.0,
            h: 600.0,
        };
        let (sx, sy) = cam.project(&cam.target, &vp).unwrap();
        assert!((sx - 410.0).abs() < 1e-3 && (sy - 320.0).abs() < 1e-3);
        let p = Vector3::new(0.55, 0.05, 0.33);
        let (sx, sy) = cam.project(&p, &vp).unwrap();
        let (o, d) = cam.ray(sx, sy, &vp);
        let closest = o + d * (p - o).dot(&d);
        assert!((closest - p).norm() < 1e-6);
        let n = (cam.eye() - cam.target).normalize();
        let hit = ray_plane(&o, &d, &p, &n).unwrap();
        assert!((hit - p).norm() < 1e-6);
    }

    /// The new user: 200 px of drag turned the view 180° and went under the floor.
    #[test]
    fn orbiting_is_gentle_and_stays_above_the_floor() {
        let mut cam = OrbitCamera::default();
        let yaw = cam.yaw_rad;
        cam.orbit(200.0, 0.0);
        assert!((cam.yaw_rad - yaw).abs().to_degrees() < 60.0);
        for _ in 0..50 {
            cam.orbit(0.0, -100.0);
        }
        assert!(cam.eye().z >= EYE_MIN_Z_M - 1e-9, "eye {}", cam.eye());
        for _ in 0..50 {
            cam.orbit(0.0, 100.0);
        }
        assert!((cam.pitch_rad - PITCH_MAX_RAD).abs() < 1e-12);
        // Zooming out below the horizon and panning down keep the eye above the floor.
        cam.pitch_rad = cam.min_pitch();
        cam.zoom(-2000.0);
        cam.pan(0.0, -5000.0, 500.0);
        assert!(cam.eye().z >= EYE_MIN_Z_M - 1e-9 && cam.target.z >= 0.0);
    }

    #[test]
    fn view_presets_look_from_above_the_front_and_the_side() {
        let mut cam = OrbitCamera::default();
        let work = Vector3::new(0.5, 0.1, 0.12);
        cam.preset(ViewPreset::Top, work);
        let d = (cam.target - cam.eye()).normalize();
        assert!(d.z < -0.99 && cam.target == work);
        cam.preset(ViewPreset::Front, work);
        assert!((cam.eye() - work).x > 0.8);
        cam.preset(ViewPreset::Side, work);
        assert!((cam.eye() - work).y < -0.8);
        cam.preset(ViewPreset::Reset, work);
        assert_eq!(cam, OrbitCamera::default());
        let vp = Viewport {
            x: 0.0,
            y: 0.0,
            w: 800.0,
            h: 600.0,
        };
        // A 1 cm segment at the target spans points_per_m / 100 points on screen.
        let ppm = cam.points_per_m(&cam.target, &vp);
        let right = (cam.target - cam.eye()).cross(&Vector3::z()).normalize() * 0.01;
        let a = cam.project(&cam.target, &vp).unwrap();
        let b = cam.project(&(cam.target + right), &vp).unwrap();
        let px = (b.0 - a.0).hypot(b.1 - a.1) as f64;
        assert!(
            (px - ppm * 0.01).abs() < 0.05 * px,
            "{px} vs {}",
            ppm * 0.01
        );
    }

    #[test]
    fn wgpu_projection_maps_near_and_far_to_0_and_1() {
        let cam = OrbitCamera::default();
        let m = cam.projection_wgpu(1.5);
        let near = m * Vector4::new(0.0, 0.0, -cam.near_m, 1.0);
        let far = m * Vector4::new(0.0, 0.0, -cam.far_m, 1.0);
        assert!((near.z / near.w).abs() < 1e-12);
        assert!((far.z / far.w - 1.0).abs() < 1e-12);
    }
}
