//! Robot model: URDF loading (urdf-rs), fixed-joint merging, and the controller's own
//! kinematics and gravity: forward kinematics, the world-frame geometric Jacobian at the tool
//! centre point, and g(q). f64, nalgebra, no allocation per call.
//!
//! Frames: frame 0 is the URDF root link (the world); frame i (1..=6) is the link driven by
//! the i-th revolute joint. Links attached by fixed joints are folded into the frame of their
//! moving ancestor (inertia merged, visuals kept with their offset).

use nalgebra::{Isometry3, Matrix3, Matrix6, Translation3, Unit, UnitQuaternion, Vector3, Vector6};
use serde::Serialize;
use std::collections::HashMap;

/// Degrees of freedom of the supported arms.
pub const DOF: usize = 6;

/// The default robot: a UR5e-class arm written for vguide from public parameters.
pub const UR5E_URDF: &str = include_str!("../robots/ur5e.urdf");
/// Default tool centre point: 10 cm out of the flange along its z axis (a stylus-like tool).
pub const DEFAULT_TCP_OFFSET_M: [f64; 3] = [0.0, 0.0, 0.1];
/// Home configuration of the default arm: elbow up, tool pointing straight down, TCP at
/// about (0.49, 0.13, 0.39) m.
pub const UR5E_HOME_Q: [f64; DOF] = [
    0.0,
    -std::f64::consts::FRAC_PI_2,
    std::f64::consts::FRAC_PI_2,
    -std::f64::consts::FRAC_PI_2,
    -std::f64::consts::FRAC_PI_2,
    0.0,
];
/// Standard gravity, world −z.
pub const GRAVITY_M_PER_S2: Vector3<f64> = Vector3::new(0.0, 0.0, -9.81);

/// Errors loading a robot model.
#[derive(Debug, thiserror::Error)]
pub enum RobotError {
    /// urdf-rs or the XML parser rejected the file.
    #[error("URDF parse error: {0}")]
    Parse(String),
    /// The tip link is not in the URDF or not reachable from the root.
    #[error("no kinematic chain from the root link to `{tip}`")]
    NoChainTo { tip: String },
    /// The chain does not have exactly six revolute joints.
    #[error("the chain to `{tip}` has {got} revolute joints, vguide needs {need}")]
    WrongDof {
        tip: String,
        got: usize,
        need: usize,
    },
    /// A joint type or topology vguide does not simulate.
    #[error("joint `{joint}`: {reason}")]
    Unsupported { joint: String, reason: String },
    /// A physically invalid value.
    #[error("{what} is invalid: {reason}")]
    Invalid { what: String, reason: String },
}

/// A revolute joint of the chain.
#[derive(Clone, Debug, PartialEq)]
pub struct Joint {
    /// URDF joint name.
    pub name: String,
    /// Joint frame in the previous moving frame (fixed joints before it folded in).
    pub parent_from_joint: Isometry3<f64>,
    /// Rotation axis in the joint frame (unit).
    pub axis: Unit<Vector3<f64>>,
    /// Position limits, rad.
    pub lower_rad: f64,
    pub upper_rad: f64,
    /// Torque limit, N·m (URDF `effort`).
    pub effort_n_m: f64,
    /// Speed limit, rad/s (URDF `velocity`).
    pub velocity_rad_per_s: f64,
    /// Reflected rotor inertia, kg·m² (`<vguide_drive armature=…/>`; 0 if absent).
    pub armature_kg_m2: f64,
    /// Viscous friction, N·m·s/rad (URDF `dynamics damping`, else [`default_friction`]).
    pub damping_n_m_s_per_rad: f64,
    /// Coulomb (dry) friction, N·m: the largest torque friction can oppose motion with
    /// (URDF `dynamics friction`, else [`default_friction`]).
    pub friction_n_m: f64,
}

/// Coulomb friction a URDF does not state, as a fraction of the joint's effort limit.
pub const DEFAULT_COULOMB_PER_EFFORT: f64 = 0.008;
/// Viscous friction a URDF does not state, as a fraction of the effort limit per rad/s.
pub const DEFAULT_VISCOUS_PER_EFFORT_S: f64 = 0.002;
/// The effort limit assumed for the friction defaults of a joint whose URDF gives none, N·m.
const FRICTION_REFERENCE_EFFORT_N_M: f64 = 50.0;

/// docs/architecture.md §4 "Joint friction": (Coulomb N·m, viscous N·m·s/rad) of a joint
/// whose URDF `<dynamics>` is absent or states 0 (example-robot-data's arms say
/// `damping="0.0" friction="0.0"`, a placeholder, not a measurement). Scaled by the effort
/// limit, so a wrist gets a wrist's friction: UR5e 1.2 N·m at the shoulder, 0.22 at the wrist.
pub fn default_friction(effort_n_m: f64) -> (f64, f64) {
    let effort = if effort_n_m.is_finite() {
        effort_n_m
    } else {
        FRICTION_REFERENCE_EFFORT_N_M
    };
    (
        DEFAULT_COULOMB_PER_EFFORT * effort,
        DEFAULT_VISCOUS_PER_EFFORT_S * effort,
    )
}

/// Rigid-body inertia of a moving frame, everything attached to it by fixed joints merged in.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Body {
    pub mass_kg: f64,
    /// Centre of mass in the frame.
    pub com_m: Vector3<f64>,
    /// Inertia about the centre of mass, in the frame's axes.
    pub inertia_kg_m2: Matrix3<f64>,
}

impl Body {
    const EMPTY: Body = Body {
        mass_kg: 0.0,
        com_m: Vector3::new(0.0, 0.0, 0.0),
        inertia_kg_m2: Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    };

    /// Adds `other`, given in a frame placed at `frame_from_other`, with the parallel-axis
    /// theorem: I = Σ R·I_k·Rᵀ + m_k(|d_k|²·1 − d_k·d_kᵀ), d_k = c_k − c.
    fn merge(&mut self, other: &Body, frame_from_other: &Isometry3<f64>) {
        let m = self.mass_kg + other.mass_kg;
        if m <= 0.0 {
            return;
        }
        let r = frame_from_other.rotation.to_rotation_matrix().into_inner();
        let c2 = frame_from_other * nalgebra::Point3::from(other.com_m);
        let c = (self.com_m * self.mass_kg + c2.coords * other.mass_kg) / m;
        let shift = |mass: f64, d: Vector3<f64>| {
            (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * mass
        };
        let i = self.inertia_kg_m2
            + shift(self.mass_kg, self.com_m - c)
            + r * other.inertia_kg_m2 * r.transpose()
            + shift(other.mass_kg, c2.coords - c);
        *self = Body {
            mass_kg: m,
            com_m: c,
            inertia_kg_m2: i,
        };
    }
}

/// A primitive visual shape (for the viewer), in its frame's coordinates.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Shape {
    /// Box with full side lengths, m.
    Box { size_m: [f64; 3] },
    /// Cylinder along the local z axis.
    Cylinder { radius_m: f64, length_m: f64 },
    /// Sphere.
    Sphere { radius_m: f64 },
}

/// One visual of the robot.
#[derive(Clone, Debug, PartialEq)]
pub struct Visual {
    /// 0 = the fixed base (world), i = moving link i (1..=6).
    pub frame: usize,
    /// Pose of the shape in that frame.
    pub frame_from_shape: Isometry3<f64>,
    pub shape: Shape,
    /// Linear RGBA in [0, 1].
    pub rgba: [f32; 4],
}

/// A 6-DOF serial arm.
#[derive(Clone, Debug, PartialEq)]
pub struct RobotModel {
    pub name: String,
    pub joints: [Joint; DOF],
    /// Inertia of moving frames 1..=6 (index 0 ↔ frame 1).
    pub bodies: [Body; DOF],
    /// Name of the tip link (e.g. `tool0`).
    pub tip_link: String,
    /// Tip link in moving frame 6.
    pub last_from_tip: Isometry3<f64>,
    /// Tool centre point in the tip link.
    pub tip_from_tcp: Isometry3<f64>,
    pub visuals: Vec<Visual>,
}

/// Output of [`RobotModel::forward`]. Plain data: fill one in place every tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Kinematics {
    /// Pose of moving frames 1..=6.
    pub world_from_link: [Isometry3<f64>; DOF],
    /// Tool centre point pose.
    pub world_from_tcp: Isometry3<f64>,
    /// Geometric Jacobian at the TCP, world-aligned: rows [v; ω], columns joints.
    pub jacobian: Matrix6<f64>,
    /// g(q): joint torques that hold the arm against gravity, N·m.
    pub gravity_torque: Vector6<f64>,
}

impl Default for Kinematics {
    fn default() -> Self {
        Self {
            world_from_link: [Isometry3::identity(); DOF],
            world_from_tcp: Isometry3::identity(),
            jacobian: Matrix6::zeros(),
            gravity_torque: Vector6::zeros(),
        }
    }
}

fn pose(p: &urdf_rs::Pose) -> Isometry3<f64> {
    let r = UnitQuaternion::from_euler_angles(p.rpy[0], p.rpy[1], p.rpy[2]);
    Isometry3::from_parts(Translation3::new(p.xyz[0], p.xyz[1], p.xyz[2]), r)
}

fn link_body(link: &urdf_rs::Link) -> Body {
    let i = &link.inertial;
    let m = Matrix3::new(
        i.inertia.ixx,
        i.inertia.ixy,
        i.inertia.ixz,
        i.inertia.ixy,
        i.inertia.iyy,
        i.inertia.iyz,
        i.inertia.ixz,
        i.inertia.iyz,
        i.inertia.izz,
    );
    // The inertial origin's rpy rotates the tensor into the link axes: I_link = R·I·Rᵀ.
    let o = pose(&i.origin);
    let r = o.rotation.to_rotation_matrix().into_inner();
    Body {
        mass_kg: i.mass.value,
        com_m: o.translation.vector,
        inertia_kg_m2: r * m * r.transpose(),
    }
}

/// Reads `<vguide_drive armature="…"/>` inside each `<joint>` (urdf-rs ignores it).
fn armatures(urdf: &str) -> Result<HashMap<String, f64>, RobotError> {
    let doc = roxmltree::Document::parse(urdf).map_err(|e| RobotError::Parse(e.to_string()))?;
    let mut out = HashMap::new();
    for joint in doc.descendants().filter(|n| n.has_tag_name("joint")) {
        let Some(name) = joint.attribute("name") else {
            continue;
        };
        if let Some(drive) = joint.children().find(|n| n.has_tag_name("vguide_drive"))
            && let Some(a) = drive.attribute("armature")
        {
            let v: f64 = a.trim().parse().map_err(|_| RobotError::Invalid {
                what: format!("joint `{name}` armature"),
                reason: format!("`{a}` is not a number"),
            })?;
            if !(v.is_finite() && v >= 0.0) {
                return Err(RobotError::Invalid {
                    what: format!("joint `{name}` armature"),
                    reason: format!("{v} must be ≥ 0"),
                });
            }
            out.insert(name.to_string(), v);
        }
    }
    Ok(out)
}

fn material_rgba(robot: &urdf_rs::Robot, m: &Option<urdf_rs::Material>) -> [f32; 4] {
    let grey = [0.7, 0.7, 0.72, 1.0];
    let Some(m) = m else { return grey };
    let rgba = m.color.as_ref().map(|c| c.rgba.0).or_else(|| {
        robot
            .materials
            .iter()
            .find(|g| g.name == m.name)
            .and_then(|g| g.color.as_ref().map(|c| c.rgba.0))
    });
    rgba.map(|c| [c[0] as f32, c[1] as f32, c[2] as f32, c[3] as f32])
        .unwrap_or(grey)
}

impl RobotModel {
    /// The default UR5e-class arm with the default TCP.
    pub fn ur5e() -> Self {
        Self::from_urdf(UR5E_URDF, "tool0", DEFAULT_TCP_OFFSET_M)
            .expect("the bundled ur5e.urdf is valid")
    }

    /// Loads a URDF; the chain runs from the root link to `tip_link`, the TCP is
    /// `tcp_offset_m` in the tip link's axes.
    pub fn from_urdf(
        urdf: &str,
        tip_link: &str,
        tcp_offset_m: [f64; 3],
    ) -> Result<Self, RobotError> {
        let robot =
            urdf_rs::read_from_string(urdf).map_err(|e| RobotError::Parse(e.to_string()))?;
        let arm = armatures(urdf)?;
        let children: HashMap<&str, Vec<&urdf_rs::Joint>> =
            robot.joints.iter().fold(HashMap::new(), |mut m, j| {
                m.entry(j.parent.link.as_str()).or_default().push(j);
                m
            });
        let is_child: std::collections::HashSet<&str> =
            robot.joints.iter().map(|j| j.child.link.as_str()).collect();
        let roots: Vec<&urdf_rs::Link> = robot
            .links
            .iter()
            .filter(|l| !is_child.contains(l.name.as_str()))
            .collect();
        let [root] = roots.as_slice() else {
            return Err(RobotError::Unsupported {
                joint: String::new(),
                reason: format!(
                    "the URDF must have exactly one root link, found {}",
                    roots.len()
                ),
            });
        };
        // Walk the tree: each link gets (frame index, frame_from_link).
        let mut assign: HashMap<&str, (usize, Isometry3<f64>)> = HashMap::new();
        let mut joints: Vec<Joint> = Vec::new();
        let mut stack = vec![root.name.as_str()];
        assign.insert(root.name.as_str(), (0, Isometry3::identity()));
        while let Some(link) = stack.pop() {
            let (frame, frame_from_link) = assign[link];
            for j in children.get(link).map(Vec::as_slice).unwrap_or(&[]) {
                let origin = frame_from_link * pose(&j.origin);
                let child = j.child.link.as_str();
                match j.joint_type {
                    urdf_rs::JointType::Fixed => {
                        assign.insert(child, (frame, origin));
                    }
                    urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => {
                        if frame != joints.len() {
                            return Err(RobotError::Unsupported {
                                joint: j.name.clone(),
                                reason: "moving joints must form a single serial chain".into(),
                            });
                        }
                        let axis = Vector3::from(j.axis.xyz.0);
                        let axis =
                            Unit::try_new(axis, 1e-9).ok_or_else(|| RobotError::Invalid {
                                what: format!("joint `{}` axis", j.name),
                                reason: "zero vector".into(),
                            })?;
                        let continuous = j.joint_type == urdf_rs::JointType::Continuous;
                        let effort = if j.limit.effort > 0.0 {
                            j.limit.effort
                        } else {
                            f64::INFINITY
                        };
                        let speed = if j.limit.velocity > 0.0 {
                            j.limit.velocity
                        } else {
                            f64::INFINITY
                        };
                        let (coulomb, viscous) = default_friction(effort);
                        let stated = |v: Option<f64>| v.filter(|v| v.is_finite() && *v > 0.0);
                        joints.push(Joint {
                            name: j.name.clone(),
                            parent_from_joint: origin,
                            axis,
                            lower_rad: if continuous {
                                f64::NEG_INFINITY
                            } else {
                                j.limit.lower
                            },
                            upper_rad: if continuous {
                                f64::INFINITY
                            } else {
                                j.limit.upper
                            },
                            effort_n_m: effort,
                            velocity_rad_per_s: speed,
                            armature_kg_m2: arm.get(&j.name).copied().unwrap_or(0.0),
                            damping_n_m_s_per_rad: stated(j.dynamics.as_ref().map(|d| d.damping))
                                .unwrap_or(viscous),
                            friction_n_m: stated(j.dynamics.as_ref().map(|d| d.friction))
                                .unwrap_or(coulomb),
                        });
                        assign.insert(child, (joints.len(), Isometry3::identity()));
                    }
                    _ => {
                        return Err(RobotError::Unsupported {
                            joint: j.name.clone(),
                            reason: format!("{:?} joints are not supported", j.joint_type),
                        });
                    }
                }
                stack.push(child);
            }
        }
        let &(tip_frame, last_from_tip) =
            assign.get(tip_link).ok_or_else(|| RobotError::NoChainTo {
                tip: tip_link.into(),
            })?;
        if joints.len() != DOF || tip_frame != DOF {
            return Err(RobotError::WrongDof {
                tip: tip_link.into(),
                got: joints.len().max(tip_frame),
                need: DOF,
            });
        }
        let mut bodies = [Body::EMPTY; DOF];
        let mut visuals = Vec::new();
        for link in &robot.links {
            let Some(&(frame, frame_from_link)) = assign.get(link.name.as_str()) else {
                continue;
            };
            if frame > 0 {
                bodies[frame - 1].merge(&link_body(link), &frame_from_link);
            }
            for v in &link.visual {
                let shape = match &v.geometry {
                    urdf_rs::Geometry::Box { size } => Shape::Box { size_m: size.0 },
                    urdf_rs::Geometry::Cylinder { radius, length } => Shape::Cylinder {
                        radius_m: *radius,
                        length_m: *length,
                    },
                    urdf_rs::Geometry::Capsule { radius, length } => Shape::Cylinder {
                        radius_m: *radius,
                        length_m: *length + 2.0 * radius,
                    },
                    urdf_rs::Geometry::Sphere { radius } => Shape::Sphere { radius_m: *radius },
                    // Meshes are not loaded: the viewer shows primitives only.
                    urdf_rs::Geometry::Mesh { .. } => continue,
                };
                visuals.push(Visual {
                    frame,
                    frame_from_shape: frame_from_link * pose(&v.origin),
                    shape,
                    rgba: material_rgba(&robot, &v.material),
                });
            }
        }
        for (i, b) in bodies.iter().enumerate() {
            let eig = b.inertia_kg_m2.symmetric_eigenvalues();
            if !(b.mass_kg.is_finite() && b.mass_kg > 0.0) || eig.iter().any(|&e| e < -1e-12) {
                return Err(RobotError::Invalid {
                    what: format!("inertia of the link driven by `{}`", joints[i].name),
                    reason: format!("mass {} kg, principal moments {eig:?}", b.mass_kg),
                });
            }
        }
        let joints: [Joint; DOF] = joints.try_into().map_err(|_| RobotError::WrongDof {
            tip: tip_link.into(),
            got: 0,
            need: DOF,
        })?;
        Ok(Self {
            name: robot.name,
            joints,
            bodies,
            tip_link: tip_link.into(),
            last_from_tip,
            tip_from_tcp: Isometry3::translation(tcp_offset_m[0], tcp_offset_m[1], tcp_offset_m[2]),
            visuals,
        })
    }

    /// Forward kinematics, TCP Jacobian and g(q) for gravity `gravity_m_per_s2`, into `out`.
    ///
    /// Frame i: T_i = T_{i−1}·parent_from_joint_i·Rot(axis_i, q_i); z_i, o_i its axis and origin
    /// in the world. Jacobian column i at the TCP point p: [z_i × (p − o_i); z_i].
    /// g_j = −Σ_{i≥j} m_i·(z_j × (c_i − o_j))·g, c_i the world centre of mass of body i
    /// (g(q) = ∂V/∂q with V = −Σ m_i gᵀc_i, Pinocchio's `computeGeneralizedGravity`).
    pub fn forward(&self, q: &[f64; DOF], gravity_m_per_s2: &Vector3<f64>, out: &mut Kinematics) {
        let mut t = Isometry3::identity();
        let mut axes = [Vector3::zeros(); DOF];
        let mut origins = [Vector3::zeros(); DOF];
        for i in 0..DOF {
            let j = &self.joints[i];
            let joint_frame = t * j.parent_from_joint;
            axes[i] = joint_frame.rotation * j.axis.into_inner();
            origins[i] = joint_frame.translation.vector;
            t = joint_frame * UnitQuaternion::from_axis_angle(&j.axis, q[i]);
            out.world_from_link[i] = t;
        }
        out.world_from_tcp = t * self.last_from_tip * self.tip_from_tcp;
        let p = out.world_from_tcp.translation.vector;
        for i in 0..DOF {
            let v = axes[i].cross(&(p - origins[i]));
            out.jacobian
                .fixed_view_mut::<6, 1>(0, i)
                .copy_from(&Vector6::new(
                    v.x, v.y, v.z, axes[i].x, axes[i].y, axes[i].z,
                ));
        }
        let mut coms = [Vector3::zeros(); DOF];
        for i in 0..DOF {
            coms[i] =
                (out.world_from_link[i] * nalgebra::Point3::from(self.bodies[i].com_m)).coords;
        }
        for j in 0..DOF {
            let mut g = 0.0;
            for i in j..DOF {
                let lever = axes[j].cross(&(coms[i] - origins[j]));
                g -= self.bodies[i].mass_kg * lever.dot(gravity_m_per_s2);
            }
            out.gravity_torque[j] = g;
        }
    }

    /// Numerical inverse kinematics of the TCP (damped least squares from `q0`), within the
    /// joint limits. Returns `None` if it does not converge to 1e-6 m / 1e-6 rad in 500 steps.
    pub fn inverse_kinematics(
        &self,
        target: &Isometry3<f64>,
        q0: &[f64; DOF],
    ) -> Option<[f64; DOF]> {
        let mut q = *q0;
        let mut kin = Kinematics::default();
        let lambda2 = 1e-4;
        for _ in 0..500 {
            self.forward(&q, &Vector3::zeros(), &mut kin);
            let t = &kin.world_from_tcp;
            let dp = target.translation.vector - t.translation.vector;
            let dr = (target.rotation * t.rotation.inverse()).scaled_axis();
            let e = Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z);
            if dp.norm() < 1e-6 && dr.norm() < 1e-6 {
                return Some(q);
            }
            let j = kin.jacobian;
            let jjt = j * j.transpose() + Matrix6::identity() * lambda2;
            let dq = j.transpose() * jjt.lu().solve(&e)?;
            let step = dq.amax().min(0.2) / dq.amax().max(1e-12);
            for i in 0..DOF {
                let joint = &self.joints[i];
                q[i] = (q[i] + dq[i] * step).clamp(joint.lower_rad, joint.upper_rad);
            }
        }
        None
    }

    /// Joint effort limits, N·m.
    pub fn effort_limits(&self) -> [f64; DOF] {
        std::array::from_fn(|i| self.joints[i].effort_n_m)
    }
}
