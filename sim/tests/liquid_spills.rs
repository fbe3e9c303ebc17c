//! The water is honest both ways: a cup tipped a little keeps all of it, a cup tipped past
//! the horizontal empties. Each of the first water cup and wine glass of the library (and
//! `water_cup_24` of the novel split, whose mouth the collider once closed), filled
//! with 40 spheres of 4.5 mm (a pour's water), is lifted 4 cm off the table and turned about
//! the rim point on its +x side to a tilt, over 2 s, then held there for 1 s; with the water
//! at rest riding along frozen (the default) and with every sphere simulated throughout.

use clearbench_sim::objects::{Category, find_object, library};
use clearbench_sim::{ObjectPlacement, SimWorld, TIMESTEP_SECS, WorldSpec};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

const SPHERES: usize = 40;
const RADIUS_M: f64 = 0.0045;

/// The fraction of the water still in the cup after tipping it to `tilt_deg`, with water at
/// rest riding along frozen or every sphere simulated all the time.
fn kept_after_tipping(
    instance: &str,
    tilt_deg: f64,
    freezing: bool,
) -> Result<f64, Box<dyn std::error::Error>> {
    let spec = WorldSpec {
        objects: vec![ObjectPlacement {
            instance: instance.to_owned(),
            world_from_object: None,
        }],
        ..Default::default()
    };
    let mut world = SimWorld::new(spec, 7)?;
    world.set_liquid_freezing(freezing);
    for _ in 0..24 {
        world.step();
    }
    let liquid = world.add_liquid(instance, SPHERES, RADIUS_M, 11)?;
    let steps = |secs: f64| (secs / TIMESTEP_SECS).round() as usize;
    for _ in 0..steps(1.0) {
        world.step();
    }
    // The two modes differ from here: frozen water, or every sphere simulated.
    assert_eq!(
        world.liquid_frozen(instance)?,
        freezing,
        "{instance}: after settling, frozen should be {freezing}"
    );
    let model = world.objects()[instance].clone();
    let start = world.body_pose(instance)?;
    let pivot = start
        * Point3::new(
            model.inner_radius_at(model.rim_z() - 1e-3),
            0.0,
            model.rim_z(),
        );
    // Lift first, then turn about the pivot (a horizontal axis through the rim, tipping
    // towards +x), the cup scripted as a kinematic body.
    let (lift_steps, turn_steps) = (steps(0.5), steps(2.0));
    let axis = start.rotation * Vector3::y_axis();
    for k in 0..lift_steps + turn_steps + steps(1.0) {
        let lift = 0.04 * (k.min(lift_steps) as f64 / lift_steps as f64);
        let turned = (k.saturating_sub(lift_steps)).min(turn_steps) as f64 / turn_steps as f64;
        let turn = UnitQuaternion::from_axis_angle(&axis, (tilt_deg * turned).to_radians());
        let about_pivot =
            Translation3::from(pivot.coords) * turn * Translation3::from(-pivot.coords);
        let pose = Translation3::new(0.0, 0.0, lift) * about_pivot * start;
        world.drive_body(instance, &Isometry3::from(pose))?;
        world.step();
    }
    let world_from_object = world.body_pose(instance)?;
    let mut kept = 0;
    for name in &liquid {
        let p = world_from_object
            .inverse_transform_point(&Point3::from(world.body_pose(name)?.translation.vector));
        kept += usize::from(model.cavity_contains(&p, 1e-3));
    }
    Ok(kept as f64 / liquid.len() as f64)
}

#[test]
fn a_slight_tilt_keeps_the_water_and_a_full_tip_spills_it() -> Result<(), Box<dyn std::error::Error>>
{
    let cups = library();
    let mut names = Vec::new();
    for category in [Category::WaterCup, Category::WineCup] {
        let Some(cup) = cups.iter().find(|c| c.category == category) else {
            panic!("no {category:?} in the library");
        };
        names.push(cup.name.clone());
    }
    // A novel cup whose collider once closed its mouth (its top band rounded past the rim).
    names.push("water_cup_24".to_owned());
    for name in &names {
        let cup = find_object(name).unwrap_or_else(|| panic!("no {name} in the library"));
        for freezing in [true, false] {
            let slight = kept_after_tipping(&cup.name, 15.0, freezing)?;
            let tipped = kept_after_tipping(&cup.name, 120.0, freezing)?;
            println!(
                "{} (freezing {freezing}): kept {:.0} % at 15°, {:.0} % at 120°",
                cup.name,
                100.0 * slight,
                100.0 * tipped
            );
            assert!(
                slight == 1.0,
                "{} (freezing {freezing}): tipped 15° it lost {:.0} % of its water",
                cup.name,
                100.0 * (1.0 - slight)
            );
            assert!(
                tipped <= 0.1,
                "{} (freezing {freezing}): tipped 120° it kept {:.0} % of its water",
                cup.name,
                100.0 * tipped
            );
        }
    }
    Ok(())
}
