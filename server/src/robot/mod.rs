//! Robot model: URDF loading ([`urdf`], docs/robots.md), fixed-joint merging, and the
//! controller's own kinematics and gravity: forward kinematics, the world-frame geometric
//! Jacobian at the tool centre point, and g(q). f64, nalgebra, no allocation per call.
//!
//! Frames: frame 0 is the URDF root link (the world); frame i (1..=n) is the link driven by
//! the i-th revolute joint of the chain, n = 6 or 7. Links attached by fixed joints (and by
//! joints off the chain, held locked) are folded into the frame of their moving ancestor
//! (inertia merged, visuals kept with their offset).
//!
//! Joint-space values are stack arrays of [`MAX_DOF`]; entries past [`RobotModel::dof`] are
//! zero and stay zero (a zero Jacobian column, a zero torque), so a 6-joint arm pays for
//! one idle column, not for an allocation.

pub mod catalogue;
pub mod home;
pub mod mesh;
pub mod urdf;
pub mod visuals;

use nalgebra::{
    Isometry3, Matrix3, Matrix6, SMatrix, SVector, Unit, UnitQuaternion, Vector3, Vector6,
};
use serde::Serialize;
use std::path::PathBuf;

/// The most joints a chain may have (6 or 7 are supported).
pub const MAX_DOF: usize = 7;
/// The fewest joints a chain may have.
pub const MIN_DOF: usize = 6;
/// Joint-space values (angles, speeds, torques), entries past the robot's dof zero.
pub type JointArray = [f64; MAX_DOF];
/// The TCP Jacobian, rows [v; ω], one column per joint (columns past the dof zero).
pub type Jacobian = SMatrix<f64, 6, MAX_DOF>;
/// A joint-space vector for linear algebra (entries past the dof zero).
pub type JointVector = SVector<f64, MAX_DOF>;

/// Where `cargo xtask robot-data` unpacks example-robot-data (the folder
/// `package://example-robot-data/` points at; docs/robots.md): `VGUIDE_ROBOT_DATA`, else under
/// the workspace's `target/`. For the tests and the tick bench; it may not exist.
pub fn example_robot_data_root() -> PathBuf {
    std::env::var_os("VGUIDE_ROBOT_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(
                "../target/robot-data/example-robot-data-6.0.0/cmeel.prefix/share/example-robot-data",
            )
        })
}

/// `q` padded to [`MAX_DOF`] with zeros.
pub fn pad(q: &[f64]) -> JointArray {
    let mut out = [0.0; MAX_DOF];
    for (o, v) in out.iter_mut().zip(q) {
        *o = *v;
    }
    out
}

/// The default robot: a UR5e-class arm written for vguide from public parameters.
pub const UR5E_URDF: &str = include_str!("../../robots/ur5e.urdf");
/// Default tool centre point: 10 cm out of the flange along its z axis (a stylus-like tool).
pub const DEFAULT_TCP_OFFSET_M: [f64; 3] = [0.0, 0.0, 0.1];
/// Home configuration of the default arm: elbow up, tool pointing straight down, TCP at
/// about (0.49, 0.13, 0.39) m.
pub const UR5E_HOME_Q: JointArray = [
    0.0,
    -std::f64::consts::FRAC_PI_2,
    std::f64::consts::FRAC_PI_2,
    -std::f64::consts::FRAC_PI_2,
    -std::f64::consts::FRAC_PI_2,
    0.0,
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
    /// The chain does not have six or seven revolute joints.
    #[error("the chain to `{tip}` has {got} revolute joints, vguide needs 6 or 7")]
    WrongDof { tip: String, got: usize },
    /// A link the URDF needs is missing or ambiguous (the root, the default tip).
    #[error("{what}: {reason}")]
    Structure { what: String, reason: String },
    /// A visual mesh file is not there (and no fallback was asked for).
    #[error("link `{link}`: mesh `{uri}` not found (looked at: {looked})")]
    MissingMesh {
        link: String,
        uri: String,
        looked: String,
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
    pub(crate) const EMPTY: Body = Body {
        mass_kg: 0.0,
        com_m: Vector3::new(0.0, 0.0, 0.0),
        inertia_kg_m2: Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    };

    /// Adds `other`, given in a frame placed at `frame_from_other`, with the parallel-axis
    /// theorem: I = Σ R·I_k·Rᵀ + m_k(|d_k|²·1 − d_k·d_kᵀ), d_k = c_k − c.
    pub(crate) fn merge(&mut self, other: &Body, frame_from_other: &Isometry3<f64>) {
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
    /// A mesh file (STL, OBJ, COLLADA), resolved on disk, scaled per axis.
    Mesh { path: PathBuf, scale: [f64; 3] },
}

/// One visual of the robot.
#[derive(Clone, Debug, PartialEq)]
pub struct Visual {
    /// 0 = the fixed base (world), i = moving link i (1..=n).
    pub frame: usize,
    /// The URDF link the visual belongs to.
    pub link: String,
    /// Pose of the shape in that frame.
    pub frame_from_shape: Isometry3<f64>,
    pub shape: Shape,
    /// Linear RGBA in [0, 1].
    pub rgba: [f32; 4],
}

/// A serial arm of 6 or 7 revolute joints.
#[derive(Clone, Debug, PartialEq)]
pub struct RobotModel {
    /// The URDF's `<robot name>`.
    pub name: String,
    /// The chain's joints, root to tip (6 or 7).
    pub joints: Vec<Joint>,
    /// Inertia of moving frames 1..=n (index 0 ↔ frame 1).
    pub bodies: Vec<Body>,
    /// The root link (the world frame).
    pub base_link: String,
    /// The child link of each chain joint (the moving frames' names).
    pub link_names: Vec<String>,
    /// Joints off the chain, held at the value given (rad or m).
    pub locked_joints: Vec<(String, f64)>,
    /// Name of the tip link (e.g. `tool0`).
    pub tip_link: String,
    /// Tip link in the last moving frame.
    pub last_from_tip: Isometry3<f64>,
    /// Tool centre point in the tip link.
    pub tip_from_tcp: Isometry3<f64>,
    pub visuals: Vec<Visual>,
}

/// Output of [`RobotModel::forward`]. Plain data: fill one in place every tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Kinematics {
    /// Pose of moving frames 1..=n (entries past n: identity).
    pub world_from_link: [Isometry3<f64>; MAX_DOF],
    /// Tool centre point pose.
    pub world_from_tcp: Isometry3<f64>,
    /// Geometric Jacobian at the TCP, world-aligned: rows [v; ω], columns joints.
    pub jacobian: Jacobian,
    /// g(q): joint torques that hold the arm against gravity, N·m.
    pub gravity_torque: JointVector,
}

impl Default for Kinematics {
    fn default() -> Self {
        Self {
            world_from_link: [Isometry3::identity(); MAX_DOF],
            world_from_tcp: Isometry3::identity(),
            jacobian: Jacobian::zeros(),
            gravity_torque: JointVector::zeros(),
        }
    }
}

impl RobotModel {
    /// The default UR5e-class arm with the default TCP.
    pub fn ur5e() -> Self {
        Self::from_urdf(UR5E_URDF, "tool0", DEFAULT_TCP_OFFSET_M)
            .expect("the bundled ur5e.urdf is valid")
    }

    /// Loads a URDF given as text (no meshes resolved: mesh visuals are kept by file name
    /// only); the chain runs from the root link to `tip_link`, the TCP is `tcp_offset_m` in
    /// the tip link's axes.
    pub fn from_urdf(
        urdf: &str,
        tip_link: &str,
        tcp_offset_m: [f64; 3],
    ) -> Result<Self, RobotError> {
        urdf::load(&urdf::UrdfSource {
            urdf,
            tip_link: Some(tip_link),
            tcp_offset_m,
            meshes: None,
        })
    }

    /// The same arm without dry friction (every joint's `friction_n_m` = 0): for measuring
    /// inertia or the cost of rapier's friction rows.
    pub fn frictionless(&self) -> Self {
        let mut m = self.clone();
        for j in &mut m.joints {
            j.friction_n_m = 0.0;
        }
        m
    }

    /// Number of joints of the chain (6 or 7).
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// Forward kinematics, TCP Jacobian and g(q) for gravity `gravity_m_per_s2`, into `out`.
    /// Entries of `q` past [`Self::dof`] are ignored; those of `out` stay zero.
    ///
    /// Frame i: T_i = T_{i−1}·parent_from_joint_i·Rot(axis_i, q_i); z_i, o_i its axis and origin
    /// in the world. Jacobian column i at the TCP point p: [z_i × (p − o_i); z_i].
    /// g_j = −Σ_{i≥j} m_i·(z_j × (c_i − o_j))·g, c_i the world centre of mass of body i
    /// (g(q) = ∂V/∂q with V = −Σ m_i gᵀc_i, Pinocchio's `computeGeneralizedGravity`).
    pub fn forward(&self, q: &JointArray, gravity_m_per_s2: &Vector3<f64>, out: &mut Kinematics) {
        let n = self.dof();
        let mut t = Isometry3::identity();
        let mut axes = [Vector3::zeros(); MAX_DOF];
        let mut origins = [Vector3::zeros(); MAX_DOF];
        for i in 0..n {
            let j = &self.joints[i];
            let joint_frame = t * j.parent_from_joint;
            axes[i] = joint_frame.rotation * j.axis.into_inner();
            origins[i] = joint_frame.translation.vector;
            t = joint_frame * UnitQuaternion::from_axis_angle(&j.axis, q[i]);
            out.world_from_link[i] = t;
        }
        out.world_from_tcp = t * self.last_from_tip * self.tip_from_tcp;
        let p = out.world_from_tcp.translation.vector;
        for i in 0..n {
            let v = axes[i].cross(&(p - origins[i]));
            out.jacobian
                .fixed_view_mut::<6, 1>(0, i)
                .copy_from(&Vector6::new(
                    v.x, v.y, v.z, axes[i].x, axes[i].y, axes[i].z,
                ));
        }
        let mut coms = [Vector3::zeros(); MAX_DOF];
        for i in 0..n {
            coms[i] =
                (out.world_from_link[i] * nalgebra::Point3::from(self.bodies[i].com_m)).coords;
        }
        for j in 0..n {
            let mut g = 0.0;
            for i in j..n {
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
        q0: &JointArray,
    ) -> Option<JointArray> {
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
            for (i, joint) in self.joints.iter().enumerate() {
                q[i] = (q[i] + dq[i] * step).clamp(joint.lower_rad, joint.upper_rad);
            }
        }
        None
    }

    /// Joint effort limits, N·m (entries past the dof: 0).
    pub fn effort_limits(&self) -> JointArray {
        std::array::from_fn(|i| self.joints.get(i).map_or(0.0, |j| j.effort_n_m))
    }

    /// Whether `q` is finite and inside every joint's limits (entries past the dof: 0).
    pub fn within_limits(&self, q: &JointArray) -> bool {
        q.iter()
            .enumerate()
            .all(|(i, &v)| match self.joints.get(i) {
                Some(j) => v.is_finite() && v >= j.lower_rad && v <= j.upper_rad,
                None => v == 0.0,
            })
    }
}
