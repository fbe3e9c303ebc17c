//! Fixed-seed oracle pick-and-place episodes of a water cup and a wine glass, alone and among
//! distractors, succeed with the camera's exact pose (no calibration error: the robot's
//! mechanics alone): the object is lifted 5 cm and held for 1 s, then rests upright within
//! 3 cm of the target; with a wrong size the object is still set down on the table. The rates
//! under the default calibration error are measured in `success_rates.rs`.

use clearbench_robot::{PackagePath, UrdfDocument};
use clearbench_tasks::{
    CalibrationError, EpisodeRun, PoseSource, default_fetch_urdf, pick_and_place,
};

#[test]
fn oracle_pick_and_place_of_cups() -> Result<(), Box<dyn std::error::Error>> {
    let doc = UrdfDocument::load(&default_fetch_urdf(), &PackagePath::default())?;
    let distractors = ["bowl_11", "bowl_09"].map(String::from);
    for (instance, others, seed) in [
        ("water_cup_10", &[][..], 1),
        ("wine_cup_11", &[][..], 4),
        ("water_cup_09", &distractors[..], 6038094601263162090),
    ] {
        let outcome = pick_and_place(
            &doc,
            instance,
            others,
            seed,
            [0.75, -0.15],
            &EpisodeRun {
                calibration_error: CalibrationError::NONE,
                ..EpisodeRun::new(&PoseSource::Oracle)
            },
        )?;
        println!("{instance} seed {seed}: {outcome:?}");
        assert!(
            outcome.pick_success && outcome.place_success == Some(true),
            "{instance}: {outcome:?}"
        );
        assert!(outcome.place_error_m < Some(0.03) && outcome.tilt_deg < Some(10.0));
    }
    Ok(())
}

#[test]
fn an_episode_past_its_budget_times_out() -> Result<(), Box<dyn std::error::Error>> {
    let doc = UrdfDocument::load(&default_fetch_urdf(), &PackagePath::default())?;
    let result = pick_and_place(
        &doc,
        "water_cup_10",
        &[],
        1,
        [0.75, -0.15],
        &EpisodeRun {
            budget_secs: 2.0,
            ..EpisodeRun::new(&PoseSource::Oracle)
        },
    );
    assert!(
        matches!(result, Err(clearbench_tasks::TaskError::Timeout { .. })),
        "{result:?}"
    );
    Ok(())
}

#[test]
fn a_wrong_height_is_set_down_where_the_arm_feels_the_table()
-> Result<(), Box<dyn std::error::Error>> {
    let doc = UrdfDocument::load(&default_fetch_urdf(), &PackagePath::default())?;
    // Only the size is wrong, by a few per cent: the nominal set-down pose is off the table by
    // millimetres to centimetres, and the guarded descent finds it.
    let source = PoseSource::NoisyOracle {
        translation_m: 0.0,
        rotation_deg: 0.0,
        scale_rel: 0.08,
    };
    for seed in [1, 2, 3] {
        let outcome = pick_and_place(
            &doc,
            "wine_cup_10",
            &[],
            seed,
            [0.75, -0.15],
            &EpisodeRun {
                calibration_error: CalibrationError::NONE,
                ..EpisodeRun::new(&source)
            },
        )?;
        println!("seed {seed}: {outcome:?}");
        let scale_rel = outcome.pose_error.map_or(0.0, |e| e.scale_rel);
        assert!(scale_rel > 0.02, "{outcome:?}");
        assert!(
            outcome.pick_success && outcome.place_success == Some(true),
            "seed {seed}: {outcome:?}"
        );
    }
    Ok(())
}
