//! Physics step time of the Fetch + table + 3 objects scene (`cargo bench -p clearbench-sim`).

use std::path::PathBuf;

use clearbench_robot::{PackagePath, UrdfDocument};
use clearbench_sim::{ObjectPlacement, SimWorld, WorldSpec};
use criterion::{Criterion, criterion_group, criterion_main};

fn scene() -> Result<SimWorld, Box<dyn std::error::Error>> {
    let urdf = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../assets/robots/fetch/fetch.urdf");
    let doc = UrdfDocument::load(&urdf, &PackagePath::default())?;
    let q0 = doc.model()?.zero_configuration();
    let objects = ["water_cup_09", "wine_cup_10", "bowl_09"]
        .map(|name| ObjectPlacement {
            instance: name.into(),
            world_from_object: None,
        })
        .to_vec();
    let spec = WorldSpec {
        robot: Some((doc, q0)),
        objects,
        ..Default::default()
    };
    let mut world = SimWorld::new(spec, 1)?;
    // Let the objects land so that the measured steps have resting contacts.
    for _ in 0..240 {
        world.step();
    }
    Ok(world)
}

fn physics_step(c: &mut Criterion) {
    let mut world = match scene() {
        Ok(world) => world,
        Err(e) => panic!("cannot build the benchmark scene: {e}"),
    };
    c.bench_function("step fetch+table+3 objects", |b| b.iter(|| world.step()));
}

#[allow(
    missing_docs,
    reason = "criterion_group! generates an undocumented function"
)]
mod group {
    use super::*;
    criterion_group!(benches, physics_step);
}
use group::benches;
criterion_main!(benches);
