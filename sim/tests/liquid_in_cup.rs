//! Every container instance, the novel split's too, holds liquid: 50 water spheres of 4.5 mm
//! radius dropped into it stay inside after 3 s of simulation, and the container stays upright
//! on the table (with freezing off, so that the collider holds them all the time).

use clearbench_sim::objects::all_instances;
use clearbench_sim::{ObjectPlacement, SimWorld, TIMESTEP_SECS, WorldSpec};

const SPHERES: usize = 50;
const RADIUS_M: f64 = 0.0045;

#[test]
fn fifty_spheres_stay_inside_every_cup() -> Result<(), Box<dyn std::error::Error>> {
    let mut failures = Vec::new();
    for spec in all_instances() {
        let world_spec = WorldSpec {
            objects: vec![ObjectPlacement {
                instance: spec.name.clone(),
                world_from_object: None,
            }],
            ..Default::default()
        };
        let mut world = SimWorld::new(world_spec, 7)?;
        // The collider is what is tested: every sphere simulated all the time, none of them
        // riding along frozen once at rest.
        world.set_liquid_freezing(false);
        // Let the object settle on the table before filling it.
        for _ in 0..24 {
            world.step();
        }
        let liquid = world.add_liquid(&spec.name, SPHERES, RADIUS_M, 11)?;
        assert_eq!(liquid.len(), SPHERES);
        let steps = (3.0 / TIMESTEP_SECS).round() as usize;
        for _ in 0..steps {
            world.step();
        }
        let model = &world.objects()[&spec.name];
        let world_from_object = world.body_pose(&spec.name)?;
        let mut outside = 0;
        for name in &liquid {
            let world_p = nalgebra::Point3::from(world.body_pose(name)?.translation.vector);
            let p = world_from_object.inverse_transform_point(&world_p);
            if !model.cavity_contains(&p, 1e-3) {
                outside += 1;
            }
        }
        let up = world_from_object.rotation * nalgebra::Vector3::z();
        let tilt_deg = up.angle(&nalgebra::Vector3::z()).to_degrees();
        println!(
            "{}: {outside} of {SPHERES} outside, tilt {tilt_deg:.2} deg",
            spec.name
        );
        if outside > 0 {
            failures.push(format!("{}: {outside} spheres outside", spec.name));
        }
        if tilt_deg > 2.0 {
            failures.push(format!("{}: tilted {tilt_deg:.1} deg", spec.name));
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
    Ok(())
}
