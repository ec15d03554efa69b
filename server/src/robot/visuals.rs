//! A robot's visuals as the loader reads them (docs/robots.md "Robots from the command line"
//! and "Meshes"): primitives as they are, mesh URIs resolved on disk, and what a missing mesh
//! falls back to.

use super::urdf::{material_rgba, pose};
use super::{RobotError, Shape, Visual};
use nalgebra::Isometry3;
use std::path::{Path, PathBuf};

/// Where mesh files are looked for, and what to do when one is not there.
#[derive(Clone, Debug)]
pub struct MeshLookup {
    /// The folder of the URDF file (relative and `package://` URIs resolve from it and its
    /// ancestors).
    pub urdf_dir: PathBuf,
    /// `--robot-path` folders.
    pub search: Vec<PathBuf>,
    pub missing: MissingMeshes,
}

/// `--robot-missing-meshes`: a missing visual mesh is an error (default), or the link is
/// drawn with its collision geometry, or with primitives.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum MissingMeshes {
    #[default]
    Error,
    Collision,
    Primitive,
}

impl std::str::FromStr for MissingMeshes {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "error" => Ok(Self::Error),
            "collision" => Ok(Self::Collision),
            "primitive" => Ok(Self::Primitive),
            _ => Err(format!("`{s}`: expected error, collision or primitive")),
        }
    }
}

/// The visuals of one link: primitives as they are, meshes resolved on disk (or, when one
/// is missing, what `--robot-missing-meshes` says).
pub(super) fn link_visuals(
    robot: &urdf_rs::Robot,
    link: &urdf_rs::Link,
    frame: usize,
    frame_from_link: &Isometry3<f64>,
    meshes: Option<&MeshLookup>,
) -> Result<Vec<Visual>, RobotError> {
    let mut out = Vec::new();
    let visual =
        |origin: &urdf_rs::Pose, shape: Shape, material: &Option<urdf_rs::Material>| Visual {
            frame,
            link: link.name.clone(),
            frame_from_shape: frame_from_link * pose(origin),
            shape,
            rgba: material_rgba(robot, material),
        };
    for v in &link.visual {
        match primitive(&v.geometry) {
            Some(shape) => out.push(visual(&v.origin, shape, &v.material)),
            None => {
                let urdf_rs::Geometry::Mesh { filename, scale } = &v.geometry else {
                    continue;
                };
                let scale = scale.map_or([1.0; 3], |s| s.0);
                let Some(lookup) = meshes else {
                    continue;
                };
                match resolve_mesh(filename, lookup) {
                    Ok(path) => {
                        out.push(visual(&v.origin, Shape::Mesh { path, scale }, &v.material))
                    }
                    Err(looked) => match lookup.missing {
                        MissingMeshes::Error => {
                            return Err(RobotError::MissingMesh {
                                link: link.name.clone(),
                                uri: filename.clone(),
                                looked,
                            });
                        }
                        MissingMeshes::Primitive => {}
                        MissingMeshes::Collision => {
                            for c in &link.collision {
                                let shape = match &c.geometry {
                                    urdf_rs::Geometry::Mesh { filename, scale } => {
                                        resolve_mesh(filename, lookup).ok().map(|path| {
                                            Shape::Mesh {
                                                path,
                                                scale: scale.map_or([1.0; 3], |s| s.0),
                                            }
                                        })
                                    }
                                    g => primitive(g),
                                };
                                if let Some(shape) = shape {
                                    out.push(visual(&c.origin, shape, &v.material));
                                }
                            }
                        }
                    },
                }
            }
        }
    }
    Ok(out)
}

fn primitive(g: &urdf_rs::Geometry) -> Option<Shape> {
    Some(match g {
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
        urdf_rs::Geometry::Mesh { .. } => return None,
    })
}

/// Resolves a mesh URI: `package://PKG/rest` against the URDF's folder and its ancestors (a
/// folder named PKG, or one holding PKG) and the `--robot-path` folders; `file://` and
/// absolute paths as they are; relative paths against the URDF's folder, then the search
/// folders. `Err` lists where it looked.
pub fn resolve_mesh(uri: &str, lookup: &MeshLookup) -> Result<PathBuf, String> {
    let mut candidates: Vec<PathBuf> = Vec::new();
    if let Some(rest) = uri.strip_prefix("package://") {
        let (pkg, rel) = rest.split_once('/').unwrap_or((rest, ""));
        for dir in lookup.urdf_dir.ancestors() {
            if dir.file_name().is_some_and(|n| n == pkg) {
                candidates.push(dir.join(rel));
            }
            candidates.push(dir.join(pkg).join(rel));
        }
        for dir in &lookup.search {
            candidates.push(dir.join(pkg).join(rel));
            candidates.push(dir.join(rel));
        }
    } else {
        let path = uri.strip_prefix("file://").unwrap_or(uri);
        let p = Path::new(path);
        if p.is_absolute() {
            candidates.push(p.to_path_buf());
        } else {
            candidates.push(lookup.urdf_dir.join(p));
            candidates.extend(lookup.search.iter().map(|d| d.join(p)));
        }
    }
    candidates
        .iter()
        .find(|c| c.is_file())
        .cloned()
        .ok_or_else(|| {
            candidates
                .iter()
                .map(|c| c.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn package_uris_resolve_against_the_urdf_folder_and_its_ancestors() {
        let dir = tempfile::tempdir().unwrap();
        let pkg = dir.path().join("share/my_robot");
        std::fs::create_dir_all(pkg.join("meshes")).unwrap();
        std::fs::create_dir_all(pkg.join("urdf")).unwrap();
        std::fs::write(pkg.join("meshes/a.stl"), b"solid").unwrap();
        let lookup = MeshLookup {
            urdf_dir: pkg.join("urdf"),
            search: vec![],
            missing: MissingMeshes::Error,
        };
        assert_eq!(
            resolve_mesh("package://my_robot/meshes/a.stl", &lookup).unwrap(),
            pkg.join("meshes/a.stl")
        );
        assert_eq!(
            resolve_mesh("../meshes/a.stl", &lookup).unwrap(),
            pkg.join("urdf/../meshes/a.stl")
        );
        let e = resolve_mesh("package://other/a.stl", &lookup).unwrap_err();
        assert!(e.contains("other"), "{e}");
    }
}
