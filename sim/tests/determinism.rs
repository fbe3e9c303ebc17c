//! Same seed and same commands give a bit-identical world after 1000 steps; another seed does not.

use std::path::PathBuf;

use clearbench_robot::{PackagePath, UrdfDocument};
use clearbench_sim::{ObjectPlacement, SimWorld, WorldSpec};

fn run(seed: u64) -> Result<Vec<u8>, Box<dyn std::error::Error>> {
    let urdf = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../assets/robots/fetch/fetch.urdf");
    let doc = UrdfDocument::load(&urdf, &PackagePath::default())?;
    let model = doc.model()?;
    let q0 =
        model.configuration_from_named([("torso_lift_joint", 0.1), ("elbow_flex_joint", 0.5)])?;
    let objects = ["water_cup_09", "wine_cup_10", "bowl_09"]
        .map(|name| ObjectPlacement {
            instance: name.into(),
            world_from_object: None,
        })
        .to_vec();
    let spec = WorldSpec {
        robot: Some((doc, q0.clone())),
        objects,
        ..Default::default()
    };
    let mut world = SimWorld::new(spec, seed)?;
    world.add_liquid("water_cup_09", 20, 0.0045, seed)?;
    let shoulder = model.dof_of("shoulder_pan_joint")?;
    for step in 0..1000 {
        // A slow sweep of the shoulder: the same command sequence for both runs.
        let mut q = q0.clone();
        q[shoulder] = 0.5 * (step as f64 * 0.01).sin();
        world.set_joint_command(&q)?;
        world.step();
    }
    Ok(world.state_bytes())
}

#[test]
fn same_seed_same_commands_bit_identical_state() -> Result<(), Box<dyn std::error::Error>> {
    let a = run(42)?;
    let b = run(42)?;
    assert!(!a.is_empty());
    assert!(a == b, "two runs with seed 42 diverged");
    let c = run(43)?;
    assert!(a != c, "a different seed must place the objects elsewhere");
    Ok(())
}
