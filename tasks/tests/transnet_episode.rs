//! With `--pose-source transnet` the robot perceives the cup with the shipped segmentation and
//! TransNet weights from its head camera (predicted masks, the benchmark's default): the
//! estimate lies within 2 cm and 5° of the truth, the cup is picked, and the episode gives
//! byte-identical outcomes when repeated, also when profiled, which looks and then raises the
//! arm one after the other instead of at once.

use clearbench_robot::{PackagePath, UrdfDocument};
use clearbench_tasks::record::EpisodeLog;
use clearbench_tasks::{EpisodeRun, Masks, PoseSource, default_fetch_urdf, pick_and_place};

#[test]
fn transnet_perceives_and_picks_a_cup() -> Result<(), Box<dyn std::error::Error>> {
    let doc = UrdfDocument::load(&default_fetch_urdf(), &PackagePath::default())?;
    let distractors = ["bowl_11", "bowl_09"].map(String::from);
    let source = PoseSource::Transnet {
        masks: Masks::Predicted,
    };
    let run = |log: &EpisodeLog| {
        pick_and_place(
            &doc,
            "water_cup_09",
            &distractors,
            6038094601263162090,
            [0.75, -0.15],
            &EpisodeRun {
                log,
                ..EpisodeRun::new(&source)
            },
        )
    };
    let outcome = run(&EpisodeLog::none())?;
    println!("{outcome:?}");
    let error = outcome.pose_error.ok_or("no estimate of the cup")?;
    assert!(error.translation_m < 0.02, "{outcome:?}");
    assert!(error.rotation_deg < 5.0, "{outcome:?}");
    assert!(outcome.pick_success, "{outcome:?}");
    let again = run(&EpisodeLog::none())?;
    assert_eq!(
        serde_json::to_string(&outcome)?,
        serde_json::to_string(&again)?
    );
    let profiled = run(&EpisodeLog {
        profile: true,
        ..EpisodeLog::none()
    })?;
    assert!(profiled.profile.is_some());
    let profiled = clearbench_tasks::EpisodeOutcome {
        profile: None,
        ..profiled
    };
    assert_eq!(
        serde_json::to_string(&outcome)?,
        serde_json::to_string(&profiled)?
    );
    Ok(())
}
