//! The server's robots (docs/robots.md "Robots from the command line"): the built-in `ur5e`
//! (the default) and every `--robot NAME=PATH.urdf[:TIP_LINK]`, each with its home
//! configuration and the description the viewer draws it from.

use super::mesh::MeshBlob;
use super::urdf::{MeshLookup, MissingMeshes, UrdfSource};
use super::{JointArray, RobotError, RobotModel, Shape, UR5E_HOME_Q, home, pad};
use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use std::path::PathBuf;
use std::sync::Arc;
use vguide_shared::KeyPoint;
use vguide_shared::protocol::{RobotDescription, RobotInfo, RobotJoint, RobotShape};

/// The built-in robot's name (and the default).
pub const DEFAULT_ROBOT: &str = "ur5e";

/// `--robot NAME=PATH.urdf[:TIP_LINK]`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RobotSpec {
    pub name: String,
    pub path: PathBuf,
    pub tip_link: Option<String>,
}

impl std::str::FromStr for RobotSpec {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (name, rest) = s
            .split_once('=')
            .ok_or_else(|| format!("`{s}`: expected NAME=PATH.urdf[:TIP_LINK]"))?;
        let name = name.trim();
        if name.is_empty()
            || !name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
        {
            return Err(format!(
                "`{name}`: a robot name is letters, digits, `_` and `-`"
            ));
        }
        // The tip follows the last `:` when what precedes it names a URDF file.
        let (path, tip) = match rest.rsplit_once(':') {
            Some((p, t)) if !t.contains('/') && (p.ends_with(".urdf") || p.ends_with(".xml")) => {
                (p, Some(t.to_string()))
            }
            _ => (rest, None),
        };
        Ok(Self {
            name: name.into(),
            path: path.into(),
            tip_link: tip.filter(|t| !t.is_empty()),
        })
    }
}

/// `--robot-home NAME=q1,…,qn` (rad).
#[derive(Clone, Debug, PartialEq)]
pub struct HomeSpec {
    pub name: String,
    pub q: Vec<f64>,
}

impl std::str::FromStr for HomeSpec {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (name, q) = s
            .split_once('=')
            .ok_or_else(|| format!("`{s}`: expected NAME=q1,…,qn"))?;
        let q = q
            .split(',')
            .map(|v| {
                v.trim()
                    .parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| format!("`{v}` in `{s}` is not a finite number"))
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self {
            name: name.trim().into(),
            q,
        })
    }
}

/// Why the catalogue cannot be built (a startup error).
#[derive(Debug, thiserror::Error)]
pub enum CatalogueError {
    #[error("robot `{name}` ({path}): {source}")]
    Robot {
        name: String,
        path: String,
        source: RobotError,
    },
    #[error("robot `{name}`: cannot read {path}: {source}")]
    Read {
        name: String,
        path: String,
        source: std::io::Error,
    },
    #[error("robot `{name}` is given twice")]
    Duplicate { name: String },
    #[error("--robot-home {name}: {reason}")]
    Home { name: String, reason: String },
}

/// One robot of the catalogue.
#[derive(Debug)]
pub struct RobotEntry {
    pub name: String,
    pub model: Arc<RobotModel>,
    /// Where sessions without a scenario start.
    pub home_q: JointArray,
    /// What the viewer draws (the WS `hello`, `GET /api/v1/robot`).
    pub description: RobotDescription,
    /// The visual meshes (`GET /api/v1/robots/{name}/meshes`), if the URDF has any.
    pub meshes: Option<Arc<MeshBlob>>,
}

impl RobotEntry {
    /// An entry without meshes (a URDF read as text, e.g. the built-in arm).
    pub fn new(name: &str, model: RobotModel, home_q: JointArray) -> Self {
        Self::with_meshes(name, model, home_q, None)
    }

    pub fn with_meshes(
        name: &str,
        model: RobotModel,
        home_q: JointArray,
        meshes: Option<Arc<MeshBlob>>,
    ) -> Self {
        let mut description = describe(name, &model);
        if meshes.is_some() {
            description.meshes_url = Some(format!("/api/v1/robots/{name}/meshes"));
        }
        Self {
            name: name.into(),
            model: Arc::new(model),
            home_q,
            description,
            meshes,
        }
    }

    /// `GET /api/v1/robots/{name}`.
    pub fn info(&self, default: bool) -> RobotInfo {
        let finite = |v: f64| v.is_finite().then_some(v);
        let m = &self.model;
        RobotInfo {
            name: self.name.clone(),
            dof: m.dof(),
            base_link: m.base_link.clone(),
            tip_link: m.tip_link.clone(),
            joints: m
                .joints
                .iter()
                .map(|j| RobotJoint {
                    name: j.name.clone(),
                    lower_rad: finite(j.lower_rad),
                    upper_rad: finite(j.upper_rad),
                    velocity_rad_per_s: finite(j.velocity_rad_per_s),
                    effort_n_m: finite(j.effort_n_m),
                    armature_kg_m2: j.armature_kg_m2,
                    damping_n_m_s_per_rad: j.damping_n_m_s_per_rad,
                    friction_n_m: j.friction_n_m,
                })
                .collect(),
            home_q: self.home_q[..m.dof()].to_vec(),
            locked_joints: m.locked_joints.clone(),
            default,
        }
    }
}

/// The server's robots; the first is the default.
#[derive(Clone, Debug)]
pub struct Robots {
    entries: Vec<Arc<RobotEntry>>,
}

impl Robots {
    /// The built-in arm alone.
    pub fn builtin() -> Self {
        Self {
            entries: vec![Arc::new(RobotEntry::new(
                DEFAULT_ROBOT,
                RobotModel::ur5e(),
                UR5E_HOME_Q,
            ))],
        }
    }

    /// The built-in arm and the `--robot` ones, with `--robot-home` applied.
    pub fn load(
        specs: &[RobotSpec],
        homes: &[HomeSpec],
        search: &[PathBuf],
        missing: MissingMeshes,
    ) -> Result<Self, CatalogueError> {
        let mut out = Self::builtin();
        for spec in specs {
            if out.get(&spec.name).is_some() {
                return Err(CatalogueError::Duplicate {
                    name: spec.name.clone(),
                });
            }
            let path = spec.path.display().to_string();
            let text =
                std::fs::read_to_string(&spec.path).map_err(|source| CatalogueError::Read {
                    name: spec.name.clone(),
                    path: path.clone(),
                    source,
                })?;
            let lookup = MeshLookup {
                urdf_dir: spec
                    .path
                    .parent()
                    .map(std::path::Path::to_path_buf)
                    .unwrap_or_default(),
                search: search.to_vec(),
                missing,
            };
            let model = super::urdf::load(&UrdfSource {
                urdf: &text,
                tip_link: spec.tip_link.as_deref(),
                tcp_offset_m: [0.0; 3],
                meshes: Some(&lookup),
            })
            .map_err(|source| CatalogueError::Robot {
                name: spec.name.clone(),
                path,
                source,
            })?;
            let meshes = super::mesh::load(&model).map_err(|source| CatalogueError::Robot {
                name: spec.name.clone(),
                path: spec.path.display().to_string(),
                source,
            })?;
            if let Some(m) = &meshes {
                tracing::info!(
                    robot = %spec.name,
                    triangles = m.triangles,
                    source_triangles = m.source_triangles,
                    bytes = m.bytes.len(),
                    "robot meshes loaded"
                );
            }
            let home = home::default_home(&model);
            out.entries.push(Arc::new(RobotEntry::with_meshes(
                &spec.name,
                model,
                home,
                meshes.map(Arc::new),
            )));
        }
        for h in homes {
            let Some(i) = out.entries.iter().position(|e| e.name == h.name) else {
                return Err(CatalogueError::Home {
                    name: h.name.clone(),
                    reason: "no robot of that name".into(),
                });
            };
            let e = &out.entries[i];
            let q = pad(&h.q);
            if h.q.len() != e.model.dof() || !e.model.within_limits(&q) {
                return Err(CatalogueError::Home {
                    name: h.name.clone(),
                    reason: format!(
                        "needs {} angles inside the joint limits, got {:?}",
                        e.model.dof(),
                        h.q
                    ),
                });
            }
            let entry = RobotEntry::with_meshes(&e.name, (*e.model).clone(), q, e.meshes.clone());
            out.entries[i] = Arc::new(entry);
        }
        Ok(out)
    }

    pub fn get(&self, name: &str) -> Option<Arc<RobotEntry>> {
        self.entries.iter().find(|e| e.name == name).cloned()
    }

    /// The default robot (`ur5e`).
    pub fn default_robot(&self) -> Arc<RobotEntry> {
        self.entries[0].clone()
    }

    pub fn list(&self) -> &[Arc<RobotEntry>] {
        &self.entries
    }

    pub fn names(&self) -> Vec<String> {
        self.entries.iter().map(|e| e.name.clone()).collect()
    }
}

/// The viewer's description: primitive visuals as they are; a moving link with no
/// primitive visual (its meshes not drawn yet, or none) gets a cylinder from its joint to
/// the next one, so every robot shows its real kinematic skeleton.
pub fn describe(name: &str, m: &RobotModel) -> RobotDescription {
    let wire = |t: &Isometry3<f64>| KeyPoint::new(t.translation.vector, *t.rotation.quaternion());
    let mut shapes: Vec<RobotShape> = m
        .visuals
        .iter()
        .filter_map(|v| {
            let (shape, size_m) = match &v.shape {
                Shape::Box { size_m } => ("box", *size_m),
                Shape::Cylinder { radius_m, length_m } => ("cylinder", [*radius_m, *length_m, 0.0]),
                Shape::Sphere { radius_m } => ("sphere", [*radius_m, 0.0, 0.0]),
                Shape::Mesh { .. } => return None,
            };
            Some(RobotShape {
                link: v.frame,
                origin: wire(&v.frame_from_shape),
                shape: shape.into(),
                size_m,
                rgba: v.rgba,
                fallback: false,
            })
        })
        .collect();
    let n = m.dof();
    let drawn = |frame: usize, shapes: &[RobotShape]| shapes.iter().any(|s| s.link == frame);
    for frame in 0..=n {
        if drawn(frame, &shapes) {
            continue;
        }
        // From this frame's origin to the next joint's (or the tool's) origin.
        let to = if frame < n {
            m.joints[frame].parent_from_joint.translation.vector
        } else {
            (m.last_from_tip * m.tip_from_tcp).translation.vector
        };
        let colour = m
            .visuals
            .iter()
            .find(|v| v.frame == frame)
            .map_or([0.75, 0.75, 0.78, 1.0], |v| v.rgba);
        shapes.extend(
            skeleton(&to)
                .into_iter()
                .map(|(origin, shape, size_m)| RobotShape {
                    link: frame,
                    origin: wire(&origin),
                    shape: shape.into(),
                    size_m,
                    rgba: colour,
                    fallback: true,
                }),
        );
    }
    let tcp = m.last_from_tip * m.tip_from_tcp;
    RobotDescription {
        name: name.into(),
        dof: n,
        joint_names: m.joints.iter().map(|j| j.name.clone()).collect(),
        shapes,
        tcp_in_last_link: wire(&tcp),
        meshes_url: None,
    }
}

/// A cylinder from the frame origin to `to` and a sphere at the origin (a joint housing).
fn skeleton(to: &Vector3<f64>) -> Vec<(Isometry3<f64>, &'static str, [f64; 3])> {
    let len = to.norm();
    let radius = (0.12 * len).clamp(0.03, 0.055);
    let mut out = vec![(Isometry3::identity(), "sphere", [radius * 1.15, 0.0, 0.0])];
    if len > 1e-6 {
        let rot = UnitQuaternion::rotation_between(&Vector3::z(), to).unwrap_or_else(|| {
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
        });
        out.push((
            Isometry3::from_parts((to * 0.5).into(), rot),
            "cylinder",
            [radius, len, 0.0],
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn robot_specs_parse_name_path_and_tip() {
        let s: RobotSpec = "panda=/x/panda.urdf:panda_hand_tcp".parse().unwrap();
        assert_eq!(s.tip_link.as_deref(), Some("panda_hand_tcp"));
        assert_eq!(s.path, PathBuf::from("/x/panda.urdf"));
        let s: RobotSpec = "ur10=rel/ur10.urdf".parse().unwrap();
        assert_eq!((s.name.as_str(), s.tip_link), ("ur10", None));
        assert!("no-equals".parse::<RobotSpec>().is_err());
        assert!("bad name=x.urdf".parse::<RobotSpec>().is_err());
        let h: HomeSpec = "ur10=0,1,2,3,4,5".parse().unwrap();
        assert_eq!(h.q.len(), 6);
        assert!("ur10=0,x".parse::<HomeSpec>().is_err());
    }

    #[test]
    fn the_builtin_catalogue_describes_the_ur5e() {
        let r = Robots::builtin();
        let e = r.default_robot();
        assert_eq!((e.name.as_str(), e.description.dof), ("ur5e", 6));
        let info = e.info(true);
        assert_eq!(info.home_q.len(), 6);
        assert_eq!(info.joints.len(), 6);
    }
}
