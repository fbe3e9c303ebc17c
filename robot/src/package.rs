//! Resolving `package://NAME/...` URIs without ROS.
//!
//! urdf-rs can expand package URIs only by shelling out to `rospack`, which a simulator host
//! rarely has. [`PackagePath`] searches directories instead, the way `ROS_PACKAGE_PATH` does: a
//! package `NAME` is found in a search directory `D` when `D/NAME` exists, when `D` itself is
//! named `NAME`, or when `D/NAME/package.xml` exists one level below (a workspace `src/`).

use std::path::{Path, PathBuf};

use crate::RobotError;

/// An ordered list of directories in which ROS packages are looked up.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct PackagePath {
    dirs: Vec<PathBuf>,
}

impl PackagePath {
    /// Search `dirs`, in order.
    pub fn new(dirs: impl IntoIterator<Item = PathBuf>) -> Self {
        Self {
            dirs: dirs.into_iter().collect(),
        }
    }

    /// Search `dirs` first, then the directories of the `ROS_PACKAGE_PATH` environment variable.
    pub fn with_env(dirs: impl IntoIterator<Item = PathBuf>) -> Self {
        let mut path = Self::new(dirs);
        if let Some(env) = std::env::var_os("ROS_PACKAGE_PATH") {
            path.dirs
                .extend(std::env::split_paths(&env).filter(|d| !d.as_os_str().is_empty()));
        }
        path
    }

    /// Appends a directory to search last.
    pub fn push(&mut self, dir: impl Into<PathBuf>) {
        self.dirs.push(dir.into());
    }

    /// The directories searched, in order.
    pub fn dirs(&self) -> &[PathBuf] {
        &self.dirs
    }

    /// The root directory of package `name`, if any search directory holds it.
    pub fn find_package(&self, name: &str) -> Option<PathBuf> {
        self.dirs.iter().find_map(|dir| {
            let inside = dir.join(name);
            if inside.is_dir() {
                return Some(inside);
            }
            if dir.file_name().is_some_and(|n| n == name) && dir.is_dir() {
                return Some(dir.clone());
            }
            None
        })
    }

    /// Resolves a mesh reference from a URDF to a file path.
    ///
    /// `package://NAME/rest` is looked up on the search path; `file://` and plain paths are taken
    /// relative to `base_dir` (the directory of the URDF file). The returned path may not exist:
    /// only an unknown package is an error, a missing file is for the caller to report.
    pub fn resolve(&self, uri: &str, base_dir: &Path) -> Result<PathBuf, RobotError> {
        if let Some(rest) = uri.strip_prefix("package://") {
            let (package, relative) = rest.split_once('/').unwrap_or((rest, ""));
            return match self.find_package(package) {
                Some(root) => Ok(root.join(relative)),
                None => Err(RobotError::PackageNotFound {
                    uri: uri.to_owned(),
                    package: package.to_owned(),
                    searched: self.dirs.clone(),
                }),
            };
        }
        let path = Path::new(uri.strip_prefix("file://").unwrap_or(uri));
        Ok(if path.is_absolute() {
            path.to_path_buf()
        } else {
            base_dir.join(path)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_a_package_inside_or_as_a_search_directory() -> Result<(), RobotError> {
        let tmp = std::env::temp_dir().join(format!("clearbench-pkg-{}", std::process::id()));
        let pkg = tmp.join("my_robot");
        std::fs::create_dir_all(pkg.join("meshes")).map_err(|source| RobotError::Io {
            path: pkg.clone(),
            source,
        })?;
        let base = Path::new("/nowhere");

        let inside = PackagePath::new([tmp.clone()]);
        assert_eq!(
            inside.resolve("package://my_robot/meshes/a.stl", base)?,
            pkg.join("meshes/a.stl")
        );
        let itself = PackagePath::new([pkg.clone()]);
        assert_eq!(
            itself.resolve("package://my_robot/meshes/a.stl", base)?,
            pkg.join("meshes/a.stl")
        );
        let err = PackagePath::new([base.to_path_buf()])
            .resolve("package://my_robot/a.stl", base)
            .err();
        assert!(
            matches!(err, Some(RobotError::PackageNotFound { ref package, .. }) if package == "my_robot")
        );
        assert_eq!(
            inside.resolve("meshes/b.obj", Path::new("/urdf"))?,
            PathBuf::from("/urdf/meshes/b.obj")
        );
        std::fs::remove_dir_all(&tmp).ok();
        Ok(())
    }
}
