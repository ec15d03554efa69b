//! Triangle meshes of the scene's primitives (boxes, cylinders, spheres, tubes, arrows, grid),
//! built on the CPU each frame and uploaded in one vertex and one index buffer.

use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};

/// One vertex: position (world, m), normal (zero = unlit), colour (RGBA).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C)]
#[cfg_attr(target_arch = "wasm32", derive(bytemuck::Pod, bytemuck::Zeroable))]
pub struct Vertex {
    pub position: [f32; 3],
    pub normal: [f32; 3],
    pub color: [f32; 4],
}

/// An indexed triangle list.
#[derive(Clone, Debug, Default)]
pub struct Mesh {
    pub vertices: Vec<Vertex>,
    pub indices: Vec<u32>,
}

fn v3(v: &Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

/// Two unit vectors orthogonal to `d` (and to each other).
fn basis(d: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let a = if d.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let u = d.cross(&a).normalize();
    let w = d.cross(&u);
    (u, w)
}

impl Mesh {
    pub fn clear(&mut self) {
        self.vertices.clear();
        self.indices.clear();
    }

    pub fn triangles(&self) -> usize {
        self.indices.len() / 3
    }

    fn base(&self) -> u32 {
        self.vertices.len() as u32
    }

    fn push(&mut self, p: Vector3<f64>, n: Vector3<f64>, color: [f32; 4]) {
        self.vertices.push(Vertex {
            position: v3(&p),
            normal: v3(&n),
            color,
        });
    }

    /// A box with full side lengths `size` at `pose`.
    pub fn add_box(&mut self, pose: &Isometry3<f64>, size: [f64; 3], color: [f32; 4]) {
        let h = Vector3::new(size[0], size[1], size[2]) * 0.5;
        for axis in 0..3 {
            for sign in [-1.0, 1.0] {
                let mut n = Vector3::zeros();
                n[axis] = sign;
                let (u, w) = ((axis + 1) % 3, (axis + 2) % 3);
                let b = self.base();
                for (su, sw) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
                    let mut p = Vector3::zeros();
                    p[axis] = sign * h[axis];
                    p[u] = su * h[u];
                    p[w] = sw * h[w];
                    // An isometry moves a point (rotation and translation); applied to a
                    // vector it would only rotate it, drawing the box at the origin.
                    self.push((pose * Point3::from(p)).coords, pose.rotation * n, color);
                }
                let quad = if sign > 0.0 {
                    [0, 1, 2, 0, 2, 3]
                } else {
                    [0, 2, 1, 0, 3, 2]
                };
                self.indices.extend(quad.iter().map(|i| b + i));
            }
        }
    }

    /// A cylinder of `radius` and `length` along the local z axis, centred at `pose`.
    pub fn add_cylinder(
        &mut self,
        pose: &Isometry3<f64>,
        radius: f64,
        length: f64,
        color: [f32; 4],
        segments: usize,
    ) {
        let z = pose.rotation * Vector3::z();
        let c = pose.translation.vector;
        self.add_cylinder_between(
            &(c - z * (length / 2.0)),
            &(c + z * (length / 2.0)),
            radius,
            color,
            segments,
            true,
        );
    }

    /// A cylinder from `a` to `b`, optionally capped.
    pub fn add_cylinder_between(
        &mut self,
        a: &Vector3<f64>,
        b: &Vector3<f64>,
        radius: f64,
        color: [f32; 4],
        segments: usize,
        caps: bool,
    ) {
        let d = b - a;
        let len = d.norm();
        if len < 1e-12 {
            return;
        }
        let d = d / len;
        let (u, w) = basis(&d);
        let base = self.base();
        for k in 0..=segments {
            let t = std::f64::consts::TAU * k as f64 / segments as f64;
            let n = u * t.cos() + w * t.sin();
            self.push(a + n * radius, n, color);
            self.push(b + n * radius, n, color);
        }
        for k in 0..segments as u32 {
            let i = base + 2 * k;
            self.indices.extend([i, i + 2, i + 1, i + 1, i + 2, i + 3]);
        }
        if caps {
            for (center, n) in [(a, -d), (b, d)] {
                let c = self.base();
                self.push(*center, n, color);
                for k in 0..=segments {
                    let t = std::f64::consts::TAU * k as f64 / segments as f64;
                    self.push(center + (u * t.cos() + w * t.sin()) * radius, n, color);
                }
                for k in 0..segments as u32 {
                    self.indices.extend([c, c + 1 + k, c + 2 + k]);
                }
            }
        }
    }

    /// A UV sphere.
    pub fn add_sphere(
        &mut self,
        center: &Vector3<f64>,
        radius: f64,
        color: [f32; 4],
        rings: usize,
        segments: usize,
    ) {
        let base = self.base();
        for r in 0..=rings {
            let phi = std::f64::consts::PI * r as f64 / rings as f64;
            for s in 0..=segments {
                let th = std::f64::consts::TAU * s as f64 / segments as f64;
                let n = Vector3::new(phi.sin() * th.cos(), phi.sin() * th.sin(), phi.cos());
                self.push(center + n * radius, n, color);
            }
        }
        let row = segments as u32 + 1;
        for r in 0..rings as u32 {
            for s in 0..segments as u32 {
                let i = base + r * row + s;
                self.indices
                    .extend([i, i + row, i + 1, i + 1, i + row, i + row + 1]);
            }
        }
    }

    /// A tube of `radius` along a polyline, colour per point.
    pub fn add_tube(
        &mut self,
        points: &[Vector3<f64>],
        colors: &[[f32; 4]],
        radius: f64,
        segments: usize,
    ) {
        if points.len() < 2 {
            return;
        }
        let base = self.base();
        // Parallel-transported frame along the curve.
        let mut tangent = (points[1] - points[0]).normalize();
        let (mut u, _) = basis(&tangent);
        for (i, p) in points.iter().enumerate() {
            let next = if i + 1 < points.len() {
                points[i + 1] - p
            } else {
                p - points[i - 1]
            };
            if next.norm() > 1e-12 {
                let t = next.normalize();
                if let Some(r) = UnitQuaternion::rotation_between(&tangent, &t) {
                    u = r * u;
                }
                tangent = t;
            }
            u = (u - tangent * u.dot(&tangent)).normalize();
            let w = tangent.cross(&u);
            let color = colors[i.min(colors.len() - 1)];
            for k in 0..=segments {
                let a = std::f64::consts::TAU * k as f64 / segments as f64;
                let n = u * a.cos() + w * a.sin();
                self.push(p + n * radius, n, color);
            }
        }
        let ring = segments as u32 + 1;
        for i in 0..points.len() as u32 - 1 {
            for k in 0..segments as u32 {
                let a = base + i * ring + k;
                self.indices
                    .extend([a, a + ring, a + 1, a + 1, a + ring, a + ring + 1]);
            }
        }
    }

    /// An arrow from `from` along `dir` (length = |dir|).
    pub fn add_arrow(
        &mut self,
        from: &Vector3<f64>,
        dir: &Vector3<f64>,
        radius: f64,
        color: [f32; 4],
    ) {
        let len = dir.norm();
        if len < 1e-9 {
            return;
        }
        let d = dir / len;
        let head = (radius * 3.0).min(len * 0.4);
        let shaft_end = from + d * (len - head);
        self.add_cylinder_between(from, &shaft_end, radius, color, 10, false);
        // Cone.
        let (u, w) = basis(&d);
        let tip = from + d * len;
        let base = self.base();
        for k in 0..=10 {
            let a = std::f64::consts::TAU * k as f64 / 10.0;
            let n = u * a.cos() + w * a.sin();
            self.push(
                shaft_end + n * radius * 2.2,
                (n + d * 0.5).normalize(),
                color,
            );
        }
        let t = self.base();
        self.push(tip, d, color);
        for k in 0..10u32 {
            self.indices.extend([base + k, base + k + 1, t]);
        }
    }

    /// A flat disc of `radius` in the horizontal plane at `center` (unlit), e.g. a shadow.
    pub fn add_disc(
        &mut self,
        center: &Vector3<f64>,
        radius: f64,
        color: [f32; 4],
        segments: usize,
    ) {
        let c = self.base();
        self.push(*center, Vector3::zeros(), color);
        for k in 0..=segments {
            let t = std::f64::consts::TAU * k as f64 / segments as f64;
            let p = center + Vector3::new(t.cos(), t.sin(), 0.0) * radius;
            self.push(p, Vector3::zeros(), color);
        }
        for k in 0..segments as u32 {
            self.indices.extend([c, c + 1 + k, c + 2 + k]);
        }
    }

    /// A vertical ribbon from the polyline `top` down to height `bottom_z` (unlit colour
    /// from `color`, shaded by a horizontal normal), e.g. the side of the contour part.
    pub fn add_curtain(&mut self, top: &[Vector3<f64>], bottom_z: f64, color: [f32; 4]) {
        if top.len() < 2 {
            return;
        }
        let base = self.base();
        for (i, p) in top.iter().enumerate() {
            let t = if i + 1 < top.len() {
                top[i + 1] - p
            } else {
                p - top[i - 1]
            };
            let n = Vector3::new(t.y, -t.x, 0.0)
                .try_normalize(1e-12)
                .unwrap_or_else(Vector3::x);
            self.push(*p, n, color);
            self.push(Vector3::new(p.x, p.y, bottom_z), n, color);
        }
        for i in 0..top.len() as u32 - 1 {
            let a = base + 2 * i;
            self.indices.extend([a, a + 1, a + 2, a + 2, a + 1, a + 3]);
        }
    }

    /// Axes of a frame: x red, y green, z blue.
    pub fn add_frame(&mut self, pose: &Isometry3<f64>, length: f64, radius: f64, alpha: f32) {
        let o = pose.translation.vector;
        for (axis, color) in [
            (Vector3::x(), [0.9, 0.2, 0.2, alpha]),
            (Vector3::y(), [0.2, 0.8, 0.2, alpha]),
            (Vector3::z(), [0.2, 0.4, 0.95, alpha]),
        ] {
            self.add_arrow(&o, &(pose.rotation * axis * length), radius, color);
        }
    }

    /// Floor grid in z = 0: thin unlit quads every `step` m over ±`extent` m.
    pub fn add_grid(&mut self, extent: f64, step: f64, width: f64, color: [f32; 4]) {
        let n = (extent / step).round() as i32;
        for i in -n..=n {
            let c = i as f64 * step;
            let strong = i == 0;
            let col = if strong {
                [color[0] * 0.6, color[1] * 0.6, color[2] * 0.6, color[3]]
            } else {
                color
            };
            let w = if strong { width * 2.0 } else { width };
            self.flat_quad(
                Vector3::new(c - w, -extent, 0.0),
                Vector3::new(c + w, extent, 0.0),
                col,
            );
            self.flat_quad(
                Vector3::new(-extent, c - w, 0.0),
                Vector3::new(extent, c + w, 0.0),
                col,
            );
        }
    }

    fn flat_quad(&mut self, lo: Vector3<f64>, hi: Vector3<f64>, color: [f32; 4]) {
        let b = self.base();
        let z = Vector3::zeros();
        for p in [
            Vector3::new(lo.x, lo.y, lo.z),
            Vector3::new(hi.x, lo.y, lo.z),
            Vector3::new(hi.x, hi.y, lo.z),
            Vector3::new(lo.x, hi.y, lo.z),
        ] {
            self.push(p, z, color);
        }
        self.indices.extend([b, b + 1, b + 2, b, b + 2, b + 3]);
    }

    /// Appends another mesh.
    pub fn append(&mut self, other: &Mesh) {
        let b = self.base();
        self.vertices.extend_from_slice(&other.vertices);
        self.indices.extend(other.indices.iter().map(|i| i + b));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn primitives_are_closed_and_indexed_in_range() {
        let mut m = Mesh::default();
        m.add_box(&Isometry3::identity(), [0.1, 0.2, 0.3], [1.0; 4]);
        assert_eq!(m.triangles(), 12);
        m.add_cylinder(&Isometry3::identity(), 0.05, 0.2, [1.0; 4], 12);
        m.add_sphere(&Vector3::zeros(), 0.1, [1.0; 4], 8, 12);
        let pts: Vec<_> = (0..20)
            .map(|i| Vector3::new(i as f64 * 0.01, (i as f64 * 0.3).sin() * 0.05, 0.2))
            .collect();
        m.add_tube(&pts, &[[1.0, 0.0, 0.0, 1.0]], 0.003, 8);
        m.add_frame(&Isometry3::identity(), 0.1, 0.003, 1.0);
        m.add_grid(1.0, 0.1, 0.001, [0.5; 4]);
        let n = m.vertices.len() as u32;
        assert!(m.indices.iter().all(|&i| i < n));
        assert_eq!(m.indices.len() % 3, 0);
        assert!(
            m.vertices
                .iter()
                .all(|v| v.position.iter().all(|c| c.is_finite()))
        );
    }

    /// The new user's first screenshot: the contour board was drawn at the robot's base.
    #[test]
    fn a_box_is_drawn_at_its_pose_not_at_the_origin() {
        let mut m = Mesh::default();
        let pose = Isometry3::from_parts(
            nalgebra::Translation3::new(0.5, 0.1, 0.09),
            UnitQuaternion::from_euler_angles(0.0, 0.0, 0.3),
        );
        m.add_box(&pose, [0.37, 0.37, 0.02], [1.0; 4]);
        let n = m.vertices.len() as f64;
        let c = m.vertices.iter().fold(Vector3::zeros(), |acc, v| {
            acc + Vector3::new(v.position[0], v.position[1], v.position[2]).cast::<f64>()
        }) / n;
        assert!(
            (c - Vector3::new(0.5, 0.1, 0.09)).norm() < 1e-6,
            "centre {c}"
        );
        let zs: Vec<f32> = m.vertices.iter().map(|v| v.position[2]).collect();
        assert!(
            zs.iter()
                .all(|z| (z - 0.08).abs() < 1e-6 || (z - 0.10).abs() < 1e-6)
        );
    }

    #[test]
    fn discs_and_curtains_are_indexed_in_range() {
        let mut m = Mesh::default();
        m.add_disc(&Vector3::new(0.5, 0.1, 0.1), 0.01, [0.0, 0.0, 0.0, 0.3], 16);
        let top: Vec<_> = (0..5)
            .map(|i| Vector3::new(0.4 + 0.01 * i as f64, 0.1, 0.12))
            .collect();
        m.add_curtain(&top, 0.1, [1.0; 4]);
        assert_eq!(m.triangles(), 16 + 8);
        let n = m.vertices.len() as u32;
        assert!(m.indices.iter().all(|&i| i < n));
    }

    #[test]
    fn tube_rings_sit_at_the_radius() {
        let mut m = Mesh::default();
        let pts = [
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(0.1, 0.0, 0.0),
            Vector3::new(0.2, 0.05, 0.0),
        ];
        m.add_tube(&pts, &[[1.0; 4]], 0.01, 8);
        for (i, p) in pts.iter().enumerate() {
            for k in 0..9 {
                let v = m.vertices[i * 9 + k].position;
                let d = (Vector3::new(v[0] as f64, v[1] as f64, v[2] as f64) - p).norm();
                assert!((d - 0.01).abs() < 1e-6);
            }
        }
    }
}
