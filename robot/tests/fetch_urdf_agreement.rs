//! clearbench's own Fetch URDF and the manufacturer's give the same `world_from_link` for every
//! link they share, at seeded random configurations within the joint limits.

#[path = "../../tests/common/mod.rs"]
mod common;

use std::path::{Path, PathBuf};

use clearbench_robot::{KinematicsData, PackagePath, RobotModel, UrdfDocument, forward_kinematics};
use nalgebra::{DVector, Isometry3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn load(path: &Path, reference: &Path) -> Result<RobotModel, Box<dyn std::error::Error>> {
    let packages = PackagePath::new([reference.to_path_buf()]);
    Ok(UrdfDocument::load(path, &packages)?.model()?)
}

#[test]
fn our_fetch_matches_the_manufacturers_kinematics() -> Result<(), Box<dyn std::error::Error>> {
    let Some(reference) = common::reference_dir("our_fetch_matches_the_manufacturers_kinematics")
    else {
        return Ok(());
    };
    let ours = load(&repo().join("assets/robots/fetch/fetch.urdf"), &reference)?;
    let theirs = load(
        &reference.join("fetch_description/robots/fetch.urdf"),
        &reference,
    )?;
    let shared_links: Vec<&str> = theirs
        .links
        .iter()
        .map(|l| l.name.as_str())
        .filter(|name| ours.link_id(name).is_ok())
        .collect();
    assert_eq!(
        shared_links.len(),
        theirs.links.len(),
        "our URDF has every link"
    );
    assert_eq!(ours.n_dof(), theirs.n_dof());

    let mut rng = ChaCha8Rng::seed_from_u64(2024);
    let (mut data_ours, mut data_theirs) =
        (KinematicsData::new(&ours), KinematicsData::new(&theirs));
    let mut worst = (0.0f64, 0.0f64);
    for _ in 0..32 {
        // Sample by joint name in the manufacturer's model; continuous joints in [-π, π].
        let mut q_theirs = DVector::zeros(theirs.n_dof());
        let mut named = Vec::new();
        for (k, joint) in theirs.movable_joints().enumerate() {
            let (lo, hi) = (
                joint.lower.max(-std::f64::consts::PI),
                joint.upper.min(std::f64::consts::PI),
            );
            q_theirs[k] = rng.random_range(lo..=hi);
            named.push((joint.name.as_str(), q_theirs[k]));
        }
        let q_ours = ours.configuration_from_named(named)?;
        forward_kinematics(&ours, &Isometry3::identity(), &q_ours, &mut data_ours);
        forward_kinematics(&theirs, &Isometry3::identity(), &q_theirs, &mut data_theirs);
        for name in &shared_links {
            let a = data_ours.world_from_link[ours.link_id(name)?];
            let b = data_theirs.world_from_link[theirs.link_id(name)?];
            let dp = (a.translation.vector - b.translation.vector).norm();
            let dr = a.rotation.angle_to(&b.rotation);
            worst = (worst.0.max(dp), worst.1.max(dr));
            assert!(dp < 1e-6 && dr < 1e-6, "{name}: {dp} m, {dr} rad");
        }
    }
    println!("worst difference: {:.3e} m, {:.3e} rad", worst.0, worst.1);
    Ok(())
}

#[test]
fn manufacturers_urdf_loads_with_warnings_for_its_missing_visual_meshes()
-> Result<(), Box<dyn std::error::Error>> {
    let Some(reference) = common::reference_dir(
        "manufacturers_urdf_loads_with_warnings_for_its_missing_visual_meshes",
    ) else {
        return Ok(());
    };
    let packages = PackagePath::new([reference.clone()]);
    let doc = UrdfDocument::load(
        &reference.join("fetch_description/robots/fetch.urdf"),
        &packages,
    )?;
    let missing: Vec<String> = doc.warnings.iter().map(ToString::to_string).collect();
    assert!(!missing.is_empty());
    assert!(missing.iter().all(|w| w.contains(".dae")), "{missing:#?}");
    assert!(missing.iter().any(|w| w.contains("base_link.dae")));
    Ok(())
}
