//! `clearbench urdf`: the tree of a URDF and the pose of its links at a configuration.

use std::path::Path;

use clearbench_robot::{KinematicsData, PackagePath, UrdfDocument, forward_kinematics};
use nalgebra::Isometry3;

use crate::TaskError;

/// Parses `NAME=RAD` joint assignments, as given to `--q`.
pub fn parse_joint_values(values: &[String]) -> Result<Vec<(String, f64)>, TaskError> {
    values
        .iter()
        .map(|v| {
            let (name, value) = v.split_once('=').ok_or_else(|| {
                TaskError::Usage(format!(
                    "--q `{v}`: expected NAME=VALUE (radians or metres)"
                ))
            })?;
            let parsed: f64 = value
                .trim()
                .parse()
                .map_err(|_| TaskError::Usage(format!("--q `{v}`: `{value}` is not a number")))?;
            Ok((name.trim().to_owned(), parsed))
        })
        .collect()
}

/// What `clearbench urdf` prints.
#[derive(Debug, Clone)]
pub struct UrdfReport {
    /// Human-readable tree and poses.
    pub text: String,
    /// The same as JSON: `{"robot", "links": [{"name", "position", "quaternion"}], "joints": [...]}`.
    pub json: serde_json::Value,
    /// Loader warnings (missing meshes and their fallbacks).
    pub warnings: Vec<String>,
}

/// Loads `path`, sets the named joints (others at 0) and reports every link, or only `link`.
pub fn urdf_report(
    path: &Path,
    package_dirs: &[std::path::PathBuf],
    joint_values: &[(String, f64)],
    link: Option<&str>,
) -> Result<UrdfReport, TaskError> {
    let packages = PackagePath::with_env(package_dirs.iter().cloned());
    let doc = UrdfDocument::load(path, &packages)?;
    let model = doc.model()?;
    let q = model.configuration_from_named(joint_values.iter().map(|(n, v)| (n.as_str(), *v)))?;
    let selected = match link {
        Some(name) => vec![model.link_id(name)?],
        None => (0..model.links.len()).collect(),
    };
    let mut data = KinematicsData::new(&model);
    forward_kinematics(&model, &Isometry3::identity(), &q, &mut data);

    let mut text = String::new();
    text.push_str(&format!(
        "robot `{}`: {} links, {} joints ({} movable)\n",
        model.name,
        model.links.len(),
        model.joints.len(),
        model.n_dof()
    ));
    // The tree, depth first from the root.
    fn walk(model: &clearbench_robot::RobotModel, link: usize, depth: usize, out: &mut String) {
        for joint in model.joints.iter().filter(|j| j.parent == link) {
            let axis = joint.axis.into_inner();
            let limits = if joint.kind.is_movable() {
                format!(
                    " axis [{:.3} {:.3} {:.3}] limits [{}, {}] effort {} velocity {}",
                    axis.x, axis.y, axis.z, joint.lower, joint.upper, joint.effort, joint.velocity
                )
            } else {
                String::new()
            };
            out.push_str(&format!(
                "{}└─ {} ({}{}) → {}\n",
                "   ".repeat(depth),
                joint.name,
                joint.kind.as_str(),
                limits,
                model.links[joint.child].name
            ));
            walk(model, joint.child, depth + 1, out);
        }
    }
    text.push_str(&format!("{}\n", model.links[model.root].name));
    walk(&model, model.root, 0, &mut text);
    text.push_str(
        "
world_from_link (position m, quaternion x y z w):
",
    );
    let mut links_json = Vec::new();
    for &l in &selected {
        let pose = data.world_from_link[l];
        let p = pose.translation.vector;
        let r = pose.rotation.quaternion();
        text.push_str(&format!(
            "  {:<34} [{:>9.5} {:>9.5} {:>9.5}]  [{:>8.5} {:>8.5} {:>8.5} {:>8.5}]\n",
            model.links[l].name, p.x, p.y, p.z, r.i, r.j, r.k, r.w
        ));
        links_json.push(serde_json::json!({
            "name": model.links[l].name,
            "position": [p.x, p.y, p.z],
            "quaternion": [r.i, r.j, r.k, r.w],
        }));
    }
    let joints_json: Vec<serde_json::Value> = model
        .joints
        .iter()
        .map(|j| {
            let limited = j.lower.is_finite();
            serde_json::json!({
                "name": j.name,
                "type": j.kind,
                "parent": model.links[j.parent].name,
                "child": model.links[j.child].name,
                "axis": [j.axis.x, j.axis.y, j.axis.z],
                "lower": if limited { Some(j.lower) } else { None },
                "upper": if limited { Some(j.upper) } else { None },
                "effort": j.effort,
                "velocity": j.velocity,
                "position": j.dof.map(|d| q[d]),
            })
        })
        .collect();
    Ok(UrdfReport {
        text,
        json: serde_json::json!({ "robot": model.name, "links": links_json, "joints": joints_json }),
        warnings: doc.warnings.iter().map(ToString::to_string).collect(),
    })
}
