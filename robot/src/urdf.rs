//! Reading URDF files: parsing, `package://` resolution, and fallbacks for missing meshes.

use std::fmt;
use std::path::{Path, PathBuf};

use urdf_rs::{Geometry, Vec3};

use crate::{PackagePath, RobotError, RobotModel};

/// A problem in a URDF that does not stop it from loading.
#[derive(Clone, Debug, PartialEq)]
pub enum UrdfWarning {
    /// A mesh file that does not exist; the geometry was replaced by a fallback.
    MissingMesh {
        /// The link holding the mesh.
        link: String,
        /// `visual` or `collision`.
        role: &'static str,
        /// The reference as written in the URDF.
        uri: String,
        /// Where it was looked for.
        path: PathBuf,
        /// What replaced it.
        fallback: String,
    },
}

impl fmt::Display for UrdfWarning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            UrdfWarning::MissingMesh {
                link,
                role,
                uri,
                path,
                fallback,
            } => write!(
                f,
                "link `{link}`: {role} mesh {uri} not found at {}; using {fallback}",
                path.display()
            ),
        }
    }
}

/// A parsed URDF whose mesh references are resolved to existing files or replaced by fallbacks.
#[derive(Clone, Debug)]
pub struct UrdfDocument {
    /// The description, with every mesh `filename` an absolute path to an existing file.
    pub robot: urdf_rs::Robot,
    /// Where it came from (a path, or `<string>`).
    pub origin: String,
    /// What was replaced while loading.
    pub warnings: Vec<UrdfWarning>,
}

impl UrdfDocument {
    /// Reads and resolves the URDF file at `path`.
    pub fn load(path: &Path, packages: &PackagePath) -> Result<Self, RobotError> {
        let xml = std::fs::read_to_string(path).map_err(|source| RobotError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let base_dir = path.parent().unwrap_or(Path::new("."));
        Self::parse(&xml, &path.display().to_string(), base_dir, packages)
    }

    /// Parses URDF text; relative mesh paths are taken from `base_dir`.
    pub fn parse(
        xml: &str,
        origin: &str,
        base_dir: &Path,
        packages: &PackagePath,
    ) -> Result<Self, RobotError> {
        let mut robot = urdf_rs::read_from_string(xml).map_err(|e| RobotError::Parse {
            origin: origin.to_owned(),
            message: one_line(&e.to_string()),
        })?;
        if robot.links.is_empty() {
            return Err(RobotError::Parse {
                origin: origin.to_owned(),
                message: "no <link> elements (is this a URDF file?)".into(),
            });
        }
        let mut warnings = Vec::new();
        for link in &mut robot.links {
            // A missing collision mesh becomes a box of the link's inertia at its centre of
            // mass; a missing visual mesh becomes the link's first collision geometry.
            let inertia_fallback = (
                link.inertial.origin.clone(),
                inertia_box(&link.inertial),
                "a box of the link's inertia",
            );
            for collision in &mut link.collision {
                let (origin, geometry, what) = &inertia_fallback;
                if let Some((uri, path)) =
                    resolve_mesh(&mut collision.geometry, base_dir, packages)?
                {
                    collision.origin = origin.clone();
                    collision.geometry = geometry.clone();
                    warnings.push(UrdfWarning::MissingMesh {
                        link: link.name.clone(),
                        role: "collision",
                        uri,
                        path,
                        fallback: (*what).to_owned(),
                    });
                }
            }
            let visual_fallback = link
                .collision
                .first()
                .map(|c| {
                    (
                        c.origin.clone(),
                        c.geometry.clone(),
                        "the collision geometry",
                    )
                })
                .unwrap_or(inertia_fallback);
            for visual in &mut link.visual {
                let (origin, geometry, what) = &visual_fallback;
                if let Some((uri, path)) = resolve_mesh(&mut visual.geometry, base_dir, packages)? {
                    visual.origin = origin.clone();
                    visual.geometry = geometry.clone();
                    warnings.push(UrdfWarning::MissingMesh {
                        link: link.name.clone(),
                        role: "visual",
                        uri,
                        path,
                        fallback: (*what).to_owned(),
                    });
                }
            }
        }
        // Validate the tree now so that errors name the file.
        RobotModel::from_urdf(&robot, origin)?;
        Ok(Self {
            robot,
            origin: origin.to_owned(),
            warnings,
        })
    }

    /// The kinematic model of this document.
    pub fn model(&self) -> Result<RobotModel, RobotError> {
        RobotModel::from_urdf(&self.robot, &self.origin)
    }
}

fn one_line(message: &str) -> String {
    message.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// Sides `[x, y, z]` of the uniform box with the link's mass and principal moments, m, or a
/// 2 cm cube for a massless or degenerate link: the stand-in for geometry that is missing.
pub fn inertia_box_size(inertial: &urdf_rs::Inertial) -> [f64; 3] {
    let m = inertial.mass.value;
    let i = &inertial.inertia;
    // For a box of sides a, b, c: Ixx = m (b² + c²) / 12, and so on.
    let side = |ia: f64, ib: f64, ic: f64| (6.0 * (ib + ic - ia) / m).max(0.0).sqrt();
    let size = if m > 0.0 {
        [
            side(i.ixx, i.iyy, i.izz),
            side(i.iyy, i.izz, i.ixx),
            side(i.izz, i.ixx, i.iyy),
        ]
    } else {
        [0.0; 3]
    };
    if size.iter().all(|s| s.is_finite() && *s > 1e-3) {
        size
    } else {
        [0.02; 3]
    }
}

fn inertia_box(inertial: &urdf_rs::Inertial) -> Geometry {
    Geometry::Box {
        size: Vec3(inertia_box_size(inertial)),
    }
}

/// Rewrites a mesh reference to the absolute path of its file; returns the reference and the
/// path looked at when the file does not exist.
fn resolve_mesh(
    geometry: &mut Geometry,
    base_dir: &Path,
    packages: &PackagePath,
) -> Result<Option<(String, PathBuf)>, RobotError> {
    let Geometry::Mesh { filename, .. } = geometry else {
        return Ok(None);
    };
    let path = packages.resolve(filename, base_dir)?;
    if path.is_file() {
        *filename = path.display().to_string();
        Ok(None)
    } else {
        Ok(Some((filename.clone(), path)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn missing_mesh_warns_and_falls_back() -> Result<(), RobotError> {
        let xml = r#"<robot name="r"><link name="a">
            <inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
            <visual><geometry><mesh filename="missing.dae"/></geometry></visual>
            <collision><geometry><mesh filename="missing.stl"/></geometry></collision>
            </link></robot>"#;
        let doc = UrdfDocument::parse(
            xml,
            "<string>",
            Path::new("/nowhere"),
            &PackagePath::default(),
        )?;
        assert_eq!(doc.warnings.len(), 2);
        let link = &doc.robot.links[0];
        assert!(matches!(link.collision[0].geometry, Geometry::Box { .. }));
        assert!(matches!(link.visual[0].geometry, Geometry::Box { .. }));
        assert!(doc.warnings[0].to_string().contains("missing.stl"));
        Ok(())
    }

    #[test]
    fn malformed_xml_is_a_parse_error() {
        let err = UrdfDocument::parse(
            "<robot name=",
            "bad.urdf",
            Path::new("."),
            &PackagePath::default(),
        );
        assert!(matches!(err, Err(RobotError::Parse { ref origin, .. }) if origin == "bad.urdf"));
    }
}
