//! debug
use clearbench_robot::{PackagePath, UrdfDocument};
use clearbench_sim::{SimWorld, WorldSpec};
fn main() {
    let doc = UrdfDocument::load(std::path::Path::new("assets/robots/fetch/fetch.urdf"), &PackagePath::default()).unwrap();
    let m = doc.model().unwrap();
    let joint = std::env::args().nth(1).unwrap_or("shoulder_lift_joint".into());
    let v: f64 = std::env::args().nth(2).map(|s| s.parse().unwrap()).unwrap_or(0.3);
    let q0 = m.configuration_from_named([(joint.as_str(), v)]).unwrap();
    let mut w = SimWorld::new(WorldSpec { robot: Some((doc, q0)), table: None, ..Default::default() }, 0).unwrap();
    for k in 0..2400 { if k % 400 == 0 || k < 3  { let q = w.joint_positions().unwrap(); println!("{k}: q {:.4?} grip {:.4?}", q.as_slice(), w.link_pose("gripper_link").unwrap().translation.vector.as_slice()); } w.step(); }
}
