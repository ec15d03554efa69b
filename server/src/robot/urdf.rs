//! URDF → [`RobotModel`], by the rules of docs/robots.md "How a URDF is read": the root link
//! is the world; the chain is the moving joints on the path root → tip (6 or 7 revolute or
//! continuous joints); joints off the chain are locked (at 0, or at their lower limit when 0
//! is outside it); fixed and locked joints are rigid and what hangs on them merges into the
//! moving link above; joints without `<vguide_drive armature>` get one derived from the
//! 1 kHz stability bound ([`derived_armature`]).

use super::{Body, Joint, MAX_DOF, MIN_DOF, RobotError, RobotModel, default_friction};
use nalgebra::{Isometry3, Matrix3, Translation3, Unit, UnitQuaternion, Vector3};
use std::collections::{HashMap, HashSet};
use urdf_rs::JointType;

use super::visuals::link_visuals;
pub use super::visuals::{MeshLookup, MissingMeshes, resolve_mesh};

/// One URDF to load.
pub struct UrdfSource<'a> {
    pub urdf: &'a str,
    /// The tool link; `None`: the default rule (docs/robots.md rule 2).
    pub tip_link: Option<&'a str>,
    /// TCP in the tip link's axes, m.
    pub tcp_offset_m: [f64; 3],
    /// `None`: mesh visuals are kept unresolved (a URDF given as text, e.g. the bundled arm).
    pub meshes: Option<&'a MeshLookup>,
}

/// The margin over the stability bound of a derived armature.
pub const ARMATURE_MARGIN: f64 = 1.5;
/// Null-space posture gains of 7-joint arms (docs/robots.md "Redundant arms"): stiffness
/// N·m/rad and damping N·m·s/rad, the same on every joint.
pub const NULL_SPACE_STIFFNESS_N_M_PER_RAD: f64 = 10.0;
pub const NULL_SPACE_DAMPING_N_M_S_PER_RAD: f64 = 2.0;

pub(super) fn pose(p: &urdf_rs::Pose) -> Isometry3<f64> {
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

pub(super) fn material_rgba(robot: &urdf_rs::Robot, m: &Option<urdf_rs::Material>) -> [f32; 4] {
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

fn is_moving(t: &JointType) -> bool {
    matches!(t, JointType::Revolute | JointType::Continuous)
}

/// The URDF's tree: joints by child link and by parent link.
struct Tree<'a> {
    robot: &'a urdf_rs::Robot,
    parent_joint: HashMap<&'a str, &'a urdf_rs::Joint>,
    children: HashMap<&'a str, Vec<&'a urdf_rs::Joint>>,
    root: &'a str,
}

impl<'a> Tree<'a> {
    fn new(robot: &'a urdf_rs::Robot) -> Result<Self, RobotError> {
        let mut parent_joint = HashMap::new();
        let mut children: HashMap<&str, Vec<&urdf_rs::Joint>> = HashMap::new();
        let links: HashSet<&str> = robot.links.iter().map(|l| l.name.as_str()).collect();
        // Names identify joints and links below: a repeated joint name on the chain made an
        // 8-joint arm pass as 7 and panicked the kinematics (found by fuzzing, docs/fuzzing.md).
        let mut joint_names = HashSet::new();
        if let Some(j) = robot
            .joints
            .iter()
            .find(|j| !joint_names.insert(j.name.as_str()))
        {
            return Err(RobotError::Structure {
                what: format!("joint `{}`", j.name),
                reason: "two joints have this name".into(),
            });
        }
        if links.len() != robot.links.len() {
            let mut seen = HashSet::new();
            let l = robot.links.iter().find(|l| !seen.insert(l.name.as_str()));
            return Err(RobotError::Structure {
                what: format!("link `{}`", l.map_or("", |l| l.name.as_str())),
                reason: "two links have this name".into(),
            });
        }
        for j in &robot.joints {
            for (end, l) in [("parent", &j.parent.link), ("child", &j.child.link)] {
                if !links.contains(l.as_str()) {
                    return Err(RobotError::Structure {
                        what: format!("joint `{}`", j.name),
                        reason: format!("its {end} link `{l}` is not in the URDF"),
                    });
                }
            }
            if parent_joint.insert(j.child.link.as_str(), j).is_some() {
                return Err(RobotError::Structure {
                    what: format!("link `{}`", j.child.link),
                    reason: "it is the child of two joints (not a tree)".into(),
                });
            }
            children.entry(j.parent.link.as_str()).or_default().push(j);
        }
        let roots: Vec<&str> = robot
            .links
            .iter()
            .map(|l| l.name.as_str())
            .filter(|l| !parent_joint.contains_key(l))
            .collect();
        let [root] = roots.as_slice() else {
            return Err(RobotError::Structure {
                what: "root link".into(),
                reason: format!(
                    "the URDF must have exactly one link that is no joint's child, found {} ({})",
                    roots.len(),
                    roots.join(", ")
                ),
            });
        };
        // A cycle of joints away from the root leaves links that no walk from it reaches
        // (they panicked the loader; found by fuzzing, docs/fuzzing.md).
        let mut reached: HashSet<&str> = HashSet::from([*root]);
        let mut stack = vec![*root];
        while let Some(l) = stack.pop() {
            for j in children.get(l).into_iter().flatten() {
                if reached.insert(j.child.link.as_str()) {
                    stack.push(j.child.link.as_str());
                }
            }
        }
        if let Some(l) = robot
            .links
            .iter()
            .find(|l| !reached.contains(l.name.as_str()))
        {
            return Err(RobotError::Structure {
                what: format!("link `{}`", l.name),
                reason: format!(
                    "it is not connected to the root link `{root}` (a cycle of joints?)"
                ),
            });
        }
        Ok(Self {
            robot,
            parent_joint,
            children,
            root,
        })
    }

    fn kids(&self, link: &str) -> &[&'a urdf_rs::Joint] {
        self.children.get(link).map(Vec::as_slice).unwrap_or(&[])
    }

    /// docs/robots.md rule 2: below the one revolute joint with no revolute joint under it,
    /// `tool0` if reachable through fixed joints only, else the deepest such link.
    fn default_tip(&self) -> Result<String, RobotError> {
        let moving: Vec<&urdf_rs::Joint> = self
            .robot
            .joints
            .iter()
            .filter(|j| is_moving(&j.joint_type))
            .collect();
        let below_has_moving = |j: &urdf_rs::Joint| {
            let mut stack = vec![j.child.link.as_str()];
            while let Some(l) = stack.pop() {
                for k in self.kids(l) {
                    if is_moving(&k.joint_type) {
                        return true;
                    }
                    stack.push(k.child.link.as_str());
                }
            }
            false
        };
        let last: Vec<&&urdf_rs::Joint> = moving.iter().filter(|j| !below_has_moving(j)).collect();
        let [last] = last.as_slice() else {
            return Err(RobotError::Structure {
                what: "tip link".into(),
                reason: format!(
                    "{} revolute joints have no revolute joint below them ({}); name the tip \
                     as NAME=PATH.urdf:TIP_LINK",
                    last.len(),
                    last.iter()
                        .map(|j| j.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            });
        };
        // Breadth-first through fixed joints only, document order: the deepest wins, the
        // first found at a depth wins ties; tool0 wins outright.
        let mut best = (0usize, last.child.link.clone());
        let mut frontier = vec![(0usize, last.child.link.as_str())];
        while let Some((depth, l)) = frontier.pop() {
            if l == "tool0" {
                return Ok(l.into());
            }
            if depth > best.0 {
                best = (depth, l.into());
            }
            for k in self.kids(l).iter().rev() {
                if k.joint_type == JointType::Fixed {
                    frontier.push((depth + 1, k.child.link.as_str()));
                }
            }
        }
        Ok(best.1)
    }

    /// The joints root → `tip`, in order.
    fn path_to(&self, tip: &str) -> Result<Vec<&'a urdf_rs::Joint>, RobotError> {
        if !self.robot.links.iter().any(|l| l.name == tip) {
            return Err(RobotError::NoChainTo { tip: tip.into() });
        }
        let mut path = Vec::new();
        let mut link = tip;
        while let Some(j) = self.parent_joint.get(link) {
            path.push(*j);
            link = j.parent.link.as_str();
        }
        path.reverse();
        Ok(path)
    }
}

/// docs/robots.md rule 4: the value a joint off the chain is held at.
fn lock_value(j: &urdf_rs::Joint) -> Result<f64, RobotError> {
    match j.joint_type {
        JointType::Continuous => Ok(0.0),
        JointType::Revolute | JointType::Prismatic => {
            let (lo, hi) = (j.limit.lower, j.limit.upper);
            Ok(if lo <= 0.0 && 0.0 <= hi { 0.0 } else { lo })
        }
        JointType::Fixed => Ok(0.0),
        ref t => Err(RobotError::Unsupported {
            joint: j.name.clone(),
            reason: format!("{t:?} joints are not supported (not even off the chain)"),
        }),
    }
}

/// The joint's motion at `value`, in its frame.
fn motion(j: &urdf_rs::Joint, value: f64) -> Result<Isometry3<f64>, RobotError> {
    if j.joint_type == JointType::Fixed || value == 0.0 {
        return Ok(Isometry3::identity());
    }
    let axis =
        Unit::try_new(Vector3::from(j.axis.xyz.0), 1e-9).ok_or_else(|| RobotError::Invalid {
            what: format!("joint `{}` axis", j.name),
            reason: "zero vector".into(),
        })?;
    Ok(match j.joint_type {
        JointType::Prismatic => {
            Isometry3::translation(axis.x * value, axis.y * value, axis.z * value)
        }
        _ => Isometry3::from_parts(
            Default::default(),
            UnitQuaternion::from_axis_angle(&axis, value),
        ),
    })
}

fn chain_joint(
    j: &urdf_rs::Joint,
    parent_from_joint: Isometry3<f64>,
    armature: Option<f64>,
) -> Result<Joint, RobotError> {
    let axis =
        Unit::try_new(Vector3::from(j.axis.xyz.0), 1e-9).ok_or_else(|| RobotError::Invalid {
            what: format!("joint `{}` axis", j.name),
            reason: "zero vector".into(),
        })?;
    let continuous = j.joint_type == JointType::Continuous;
    let (lower, upper) = if continuous {
        (f64::NEG_INFINITY, f64::INFINITY)
    } else {
        (j.limit.lower, j.limit.upper)
    };
    let ordered = lower.is_finite() && upper.is_finite() && lower < upper;
    if !(continuous || ordered) {
        return Err(RobotError::Invalid {
            what: format!("joint `{}` limit", j.name),
            reason: format!("lower {lower} must be below upper {upper}"),
        });
    }
    let positive = |v: f64| {
        if v > 0.0 && v.is_finite() {
            v
        } else {
            f64::INFINITY
        }
    };
    let effort = positive(j.limit.effort);
    let (coulomb, viscous) = default_friction(effort);
    let stated = |v: Option<f64>| v.filter(|v| v.is_finite() && *v > 0.0);
    Ok(Joint {
        name: j.name.clone(),
        parent_from_joint,
        axis,
        lower_rad: lower,
        upper_rad: upper,
        effort_n_m: effort,
        velocity_rad_per_s: positive(j.limit.velocity),
        // NaN marks "derive it" until the whole chain is known.
        armature_kg_m2: armature.unwrap_or(f64::NAN),
        damping_n_m_s_per_rad: stated(j.dynamics.as_ref().map(|d| d.damping)).unwrap_or(viscous),
        friction_n_m: stated(j.dynamics.as_ref().map(|d| d.friction)).unwrap_or(coulomb),
    })
}

/// Loads one URDF (see the module doc).
pub fn load(src: &UrdfSource<'_>) -> Result<RobotModel, RobotError> {
    let robot =
        urdf_rs::read_from_string(src.urdf).map_err(|e| RobotError::Parse(e.to_string()))?;
    let arm = armatures(src.urdf)?;
    let tree = Tree::new(&robot)?;
    let tip = match src.tip_link {
        Some(t) => t.to_string(),
        None => tree.default_tip()?,
    };
    let path = tree.path_to(&tip)?;
    let chain: HashSet<&str> = path
        .iter()
        .filter(|j| j.joint_type != JointType::Fixed)
        .map(|j| j.name.as_str())
        .collect();
    for j in &path {
        if j.joint_type != JointType::Fixed && !is_moving(&j.joint_type) {
            return Err(RobotError::Unsupported {
                joint: j.name.clone(),
                reason: format!(
                    "{:?} joints on the chain are not supported (revolute and continuous are)",
                    j.joint_type
                ),
            });
        }
    }
    if !(MIN_DOF..=MAX_DOF).contains(&chain.len()) {
        return Err(RobotError::WrongDof {
            tip,
            got: chain.len(),
        });
    }
    // Walk the tree from the root: each link gets (frame index, frame_from_link).
    let mut assign: HashMap<&str, (usize, Isometry3<f64>)> = HashMap::new();
    let mut joints: Vec<Joint> = Vec::new();
    let mut link_names = Vec::new();
    let mut locked = Vec::new();
    let mut stack = vec![tree.root];
    assign.insert(tree.root, (0, Isometry3::identity()));
    while let Some(link) = stack.pop() {
        let (frame, frame_from_link) = assign[link];
        for j in tree.kids(link) {
            let origin = frame_from_link * pose(&j.origin);
            let child = j.child.link.as_str();
            if chain.contains(j.name.as_str()) {
                joints.push(chain_joint(j, origin, arm.get(&j.name).copied())?);
                link_names.push(child.to_string());
                assign.insert(child, (joints.len(), Isometry3::identity()));
            } else {
                let value = lock_value(j)?;
                if j.joint_type != JointType::Fixed {
                    locked.push((j.name.clone(), value));
                }
                assign.insert(child, (frame, origin * motion(j, value)?));
            }
            stack.push(child);
        }
    }
    let &(tip_frame, last_from_tip) = &assign[tip.as_str()];
    debug_assert_eq!(tip_frame, joints.len());
    let n = joints.len();
    let mut bodies = vec![Body::EMPTY; n];
    let mut visuals = Vec::new();
    for link in &robot.links {
        let (frame, frame_from_link) = assign[link.name.as_str()];
        if frame > 0 {
            bodies[frame - 1].merge(&link_body(link), &frame_from_link);
        }
        visuals.extend(link_visuals(
            &robot,
            link,
            frame,
            &frame_from_link,
            src.meshes,
        )?);
    }
    for (i, b) in bodies.iter().enumerate() {
        let eig = b.inertia_kg_m2.symmetric_eigenvalues();
        // `!(e > 0.0)`, not `e <= 0.0`: NaN moments (a number past f64 in the URDF parses as
        // infinity) are invalid too (found by fuzzing, docs/fuzzing.md).
        let finite = b
            .com_m
            .iter()
            .chain(b.inertia_kg_m2.iter())
            .all(|v| v.is_finite());
        if !(b.mass_kg.is_finite() && b.mass_kg > 0.0 && finite)
            || eig.iter().any(|&e| !(e > 0.0 && e.is_finite()))
        {
            return Err(RobotError::Invalid {
                what: format!(
                    "link `{}` (moved by `{}`, its fixed children merged)",
                    link_names[i], joints[i].name
                ),
                reason: format!(
                    "a moving body needs a positive mass and a positive-definite inertia; \
                     got {} kg, principal moments {:?} kg·m²",
                    b.mass_kg,
                    eig.as_slice()
                ),
            });
        }
    }
    check_frames_finite(&joints, &last_from_tip)?;
    let tip_from_tcp = Isometry3::translation(
        src.tcp_offset_m[0],
        src.tcp_offset_m[1],
        src.tcp_offset_m[2],
    );
    let reach = reach_from_joint(&joints, &(last_from_tip * tip_from_tcp));
    for (j, r) in joints.iter_mut().zip(reach) {
        if j.armature_kg_m2.is_nan() {
            j.armature_kg_m2 = derived_armature(&vguide_shared::protocol::Gains::default(), r, j);
        }
    }
    Ok(RobotModel {
        name: robot.name.clone(),
        joints,
        bodies,
        base_link: tree.root.to_string(),
        link_names,
        locked_joints: locked,
        tip_link: tip,
        last_from_tip,
        tip_from_tcp,
        visuals,
    })
}

/// Every joint origin, axis and the tip's offset must be finite: an `xyz` or `rpy` past
/// f64's range parses as infinity and made NaN poses (found by fuzzing, docs/fuzzing.md).
fn check_frames_finite(joints: &[Joint], last_from_tip: &Isometry3<f64>) -> Result<(), RobotError> {
    let finite = |t: &Isometry3<f64>| {
        t.translation
            .vector
            .iter()
            .chain(t.rotation.coords.iter())
            .all(|v| v.is_finite())
    };
    for j in joints {
        if !(finite(&j.parent_from_joint) && j.axis.iter().all(|v| v.is_finite())) {
            return Err(RobotError::Invalid {
                what: format!("joint `{}` origin or axis", j.name),
                reason: "every number must be finite".into(),
            });
        }
    }
    if !finite(last_from_tip) {
        return Err(RobotError::Invalid {
            what: "the tip link's placement".into(),
            reason: "every number must be finite".into(),
        });
    }
    Ok(())
}

/// An upper bound on the distance from each joint's axis to the TCP, over all
/// configurations: the sum of the link offsets from that joint out, m.
fn reach_from_joint(joints: &[Joint], last_from_tcp: &Isometry3<f64>) -> Vec<f64> {
    let mut out = vec![0.0; joints.len()];
    let mut acc = last_from_tcp.translation.vector.norm();
    for i in (0..joints.len()).rev() {
        out[i] = acc;
        acc += joints[i].parent_from_joint.translation.vector.norm();
    }
    out
}

/// docs/robots.md "Armature": the reflected rotor inertia a joint needs for the guide's
/// gains to be stable at 1 kHz when the URDF does not give one.
///
/// The bound of docs/architecture.md §5 for a joint seen alone: m_eff > (2·dt·B + dt²·K)/4, with K and B the
/// stiffness and damping the controller puts through that joint at the worst lever r (the
/// reach from its axis to the TCP): K = K_rot + K_lin·r² + K_ns, B = B_rot + B_lin·r² +
/// b_joint + b_speed + D_ns. The armature is that bound times [`ARMATURE_MARGIN`], link
/// inertia not counted (it only adds).
pub fn derived_armature(gains: &vguide_shared::protocol::Gains, reach_m: f64, j: &Joint) -> f64 {
    let dt = crate::rt::DT_S;
    let max3 = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
    let r2 = reach_m * reach_m;
    let k = max3(&gains.stiffness[3..])
        + max3(&gains.stiffness[..3]) * r2
        + NULL_SPACE_STIFFNESS_N_M_PER_RAD;
    let b = max3(&gains.damping[3..])
        + max3(&gains.damping[..3]) * r2
        + j.damping_n_m_s_per_rad
        + gains.joint_speed_damping_n_m_s_per_rad
        + NULL_SPACE_DAMPING_N_M_S_PER_RAD;
    ARMATURE_MARGIN * (2.0 * dt * b + dt * dt * k) / 4.0
}

#[cfg(test)]
mod tests {
    use super::*;

    const TWO_FINGERS: &str = r#"<robot name="t">
      <link name="base"/>
      <link name="a"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
      JOINTS
    </robot>"#;

    fn chain(n: usize, extra: &str) -> String {
        let mut links = String::new();
        let mut joints = String::new();
        let mut parent = "base".to_string();
        for i in 0..n {
            let l = format!("l{i}");
            links += &format!(
                r#"<link name="{l}"><inertial><mass value="1"/><origin xyz="0 0 0.05"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>"#
            );
            let axis = if i % 2 == 0 { "0 0 1" } else { "0 1 0" };
            joints += &format!(
                r#"<joint name="j{i}" type="revolute"><parent link="{parent}"/><child link="{l}"/><origin xyz="0 0 0.1"/><axis xyz="{axis}"/><limit lower="-3" upper="3" effort="50" velocity="2"/></joint>"#
            );
            parent = l;
        }
        let body = format!(
            r#"{links}{joints}<link name="flange"/><link name="tcp"/>
            <joint name="fl" type="fixed"><parent link="{parent}"/><child link="flange"/><origin xyz="0 0 0.05"/></joint>
            <joint name="tc" type="fixed"><parent link="flange"/><child link="tcp"/><origin xyz="0 0 0.1"/></joint>
            {extra}"#
        );
        TWO_FINGERS
            .replace(r#"<link name="a"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>"#, "")
            .replace("JOINTS", &body)
    }

    fn load_text(urdf: &str, tip: Option<&str>) -> Result<RobotModel, RobotError> {
        load(&UrdfSource {
            urdf,
            tip_link: tip,
            tcp_offset_m: [0.0; 3],
            meshes: None,
        })
    }

    #[test]
    fn the_default_tip_is_the_deepest_fixed_link_below_the_last_joint() {
        for n in [6, 7] {
            let m = load_text(&chain(n, ""), None).unwrap();
            assert_eq!((m.dof(), m.tip_link.as_str()), (n, "tcp"));
            assert!((m.last_from_tip.translation.vector.z - 0.15).abs() < 1e-12);
        }
    }

    #[test]
    fn joints_off_the_chain_are_locked_and_merged() {
        let finger = r#"<link name="finger"><inertial><mass value="0.5"/><inertia ixx="0.001" iyy="0.001" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial></link>
          <joint name="f" type="prismatic"><parent link="flange"/><child link="finger"/><axis xyz="0 1 0"/><limit lower="0.01" upper="0.04" effort="10" velocity="0.1"/></joint>"#;
        let m = load_text(&chain(6, finger), None).unwrap();
        assert_eq!(m.tip_link, "tcp", "a prismatic finger is never the tip");
        assert_eq!(m.locked_joints, vec![("f".to_string(), 0.01)]);
        assert!((m.bodies[5].mass_kg - 1.5).abs() < 1e-12);
    }

    #[test]
    fn bad_chains_are_errors_naming_the_element() {
        let e = load_text(&chain(5, ""), None).unwrap_err().to_string();
        assert!(e.contains("5 revolute joints"), "{e}");
        let e = load_text(&chain(8, ""), None).unwrap_err().to_string();
        assert!(e.contains("8 revolute joints"), "{e}");
        let e = load_text(&chain(6, ""), Some("nope"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("`nope`"), "{e}");
        let massless = chain(6, "").replacen(r#"<mass value="1"/>"#, r#"<mass value="0"/>"#, 1);
        let e = load_text(&massless, None).unwrap_err().to_string();
        assert!(e.contains("link `l0`"), "{e}");
        let floating = chain(
            6,
            r#"<link name="x"/><joint name="fly" type="floating"><parent link="base"/><child link="x"/></joint>"#,
        );
        let e = load_text(&floating, None).unwrap_err().to_string();
        assert!(e.contains("fly"), "{e}");
        let e = load_text("<robot name='x'><link name='a'>", None)
            .unwrap_err()
            .to_string();
        assert!(e.contains("parse"), "{e}");
        // Not a chain: a second revolute branch leaves the default tip ambiguous, naming
        // both ends; with the tip given, the other branch is held locked.
        let branch = chain(
            6,
            r#"<link name="b"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
            <joint name="side" type="revolute"><parent link="l2"/><child link="b"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="5" velocity="1"/></joint>"#,
        );
        let e = load_text(&branch, None).unwrap_err().to_string();
        assert!(e.contains("side") && e.contains("j5"), "{e}");
        let m = load_text(&branch, Some("tcp")).unwrap();
        assert_eq!(m.locked_joints, vec![("side".to_string(), 0.0)]);
        // A planar joint on the chain names it.
        let planar = chain(6, "").replacen(
            r#"name="j3" type="revolute""#,
            r#"name="j3" type="planar""#,
            1,
        );
        let e = load_text(&planar, None).unwrap_err().to_string();
        assert!(e.contains("j3"), "{e}");
    }

    #[test]
    fn a_missing_armature_is_derived_from_the_stability_bound() {
        let m = load_text(&chain(6, ""), None).unwrap();
        for j in &m.joints {
            assert!(
                j.armature_kg_m2 > 0.01 && j.armature_kg_m2 < 1.0,
                "{}",
                j.armature_kg_m2
            );
        }
        // Proximal joints see the translational gains at a longer lever.
        assert!(m.joints[0].armature_kg_m2 > m.joints[5].armature_kg_m2);
    }
}
