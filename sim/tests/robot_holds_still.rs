//! The simulated Fetch, started in a non-zero configuration and commanded to hold it, keeps its
//! gripper within 1 mm over 10 s under gravity.

use std::path::PathBuf;

use clearbench_robot::{PackagePath, UrdfDocument};
use clearbench_sim::{SimWorld, TIMESTEP_SECS, WorldSpec};

#[test]
fn gripper_drifts_less_than_a_millimetre_in_ten_seconds() -> Result<(), Box<dyn std::error::Error>>
{
    let urdf = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../assets/robots/fetch/fetch.urdf");
    let doc = UrdfDocument::load(&urdf, &PackagePath::default())?;
    let model = doc.model()?;
    // Arm stretched out sideways and forwards: the hardest pose for gravity.
    let q0 = model.configuration_from_named([
        ("torso_lift_joint", 0.2),
        ("shoulder_pan_joint", 0.6),
        ("shoulder_lift_joint", -0.3),
        ("upperarm_roll_joint", 0.4),
        ("elbow_flex_joint", 0.9),
        ("forearm_roll_joint", -0.5),
        ("wrist_flex_joint", 0.7),
        ("wrist_roll_joint", 0.3),
        ("head_tilt_joint", 0.5),
        ("r_gripper_finger_joint", 0.03),
        ("l_gripper_finger_joint", 0.03),
    ])?;
    let spec = WorldSpec {
        robot: Some((doc, q0)),
        table: None,
        ..Default::default()
    };
    let mut world = SimWorld::new(spec, 0)?;
    let start = world.link_pose("gripper_link")?;
    let steps = (10.0 / TIMESTEP_SECS).round() as usize;
    let mut worst = 0.0f64;
    for _ in 0..steps {
        world.step();
        let drift =
            (world.link_pose("gripper_link")?.translation.vector - start.translation.vector).norm();
        worst = worst.max(drift);
    }
    println!("largest gripper drift over 10 s: {:.4} mm", worst * 1e3);
    assert!(worst < 1e-3, "gripper drifted {:.3} mm", worst * 1e3);
    Ok(())
}
