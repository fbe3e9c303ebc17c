//! STL, OBJ and DAE collision meshes load into Rapier through `package://` URIs; a mesh file
//! that exists but does not parse becomes a box of the link's inertia with a warning, never a
//! silent hole.

use std::path::PathBuf;

use clearbench_robot::{PackagePath, UrdfDocument};
use clearbench_sim::{SimWorld, WorldSpec};

#[test]
fn every_format_gives_a_collider() -> Result<(), Box<dyn std::error::Error>> {
    let data = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data");
    let doc = UrdfDocument::load(
        &data.join("test_meshes/robot.urdf"),
        &PackagePath::new([data]),
    )?;
    assert!(doc.warnings.is_empty(), "{:?}", doc.warnings);
    let q0 = doc.model()?.zero_configuration();
    let spec = WorldSpec {
        robot: Some((doc, q0)),
        table: None,
        ..Default::default()
    };
    let world = SimWorld::new(spec, 0)?;
    for link in ["obj_link", "stl_link", "dae_link", "corrupt_link"] {
        assert_eq!(world.link_collider_count(link)?, 1, "{link}");
    }
    let warnings = &world.robot().ok_or("robot")?.warnings;
    assert!(
        warnings
            .iter()
            .any(|w| w.contains("corrupt_link") && w.contains("could not be loaded")),
        "{warnings:?}"
    );
    assert_eq!(
        warnings
            .iter()
            .filter(|w| w.contains("could not be loaded"))
            .count(),
        1,
        "{warnings:?}"
    );
    Ok(())
}
