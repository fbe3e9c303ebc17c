//! Physics step time of the Fetch + table + 3 objects scene (`cargo bench -p clearbench-sim`).

use std::path::PathBuf;

use clearbench_robot::{PackagePath, UrdfDocument};
use clearbench_sim::{ObjectPlacement, SimWorld, WorldSpec};
use criterion::{BatchSize, Criterion, criterion_group, criterion_main};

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
    Ok(SimWorld::new(spec, 1)?)
}

/// Steps per measured batch: the first quarter second, while the objects land and before
/// Rapier puts them to sleep. Divide the reported time by this for one step.
const STEPS: usize = 60;

fn physics_step(c: &mut Criterion) {
    let mut group = c.benchmark_group("physics");
    group.sample_size(20);
    group.bench_function("60 steps fetch+table+3 objects (awake)", |b| {
        b.iter_batched(
            || match scene() {
                Ok(world) => world,
                Err(e) => panic!("cannot build the benchmark scene: {e}"),
            },
            |mut world| {
                for _ in 0..STEPS {
                    world.step();
                }
                world
            },
            BatchSize::PerIteration,
        )
    });
    group.finish();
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
