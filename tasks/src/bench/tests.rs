use super::*;
use crate::Masks;
use std::path::Path;

#[test]
fn a_panicking_or_timed_out_episode_becomes_its_failure() {
    let crash = caught::<()>(|| panic!("joint {} exploded", 3));
    assert_eq!(crash, Err("crash: joint 3 exploded".to_owned()));
    let crash = caught::<()>(|| std::panic::panic_any(7u8));
    assert_eq!(crash, Err("crash: panic".to_owned()));
    let timeout = caught::<()>(|| Err(TaskError::Timeout { budget_secs: 2.0 }));
    assert_eq!(timeout, Err("timeout".to_owned()));
    let error = caught::<()>(|| Err(TaskError::Usage("bad".into())));
    assert_eq!(error, Err("error: bad".to_owned()));
    assert_eq!(caught(|| Ok(5)), Ok(5));
}

#[test]
fn distractors_are_seeded_other_instances() {
    let pool: Vec<String> = ["a", "b", "c", "d"].map(String::from).to_vec();
    for seed in 0..50 {
        let d = pick_distractors(&pool, "b", seed);
        assert!(d.len() <= 2 && !d.iter().any(|n| n == "b"), "{d:?}");
        assert_eq!(d, pick_distractors(&pool, "b", seed));
    }
    let counts: Vec<usize> = (0..50)
        .map(|s| pick_distractors(&pool, "b", s).len())
        .collect();
    assert!((0..=2).all(|n| counts.contains(&n)), "{counts:?}");
}

#[test]
fn shards_parse_and_split_the_list_into_disjoint_parts() {
    assert_eq!(parse_shard("2/4").ok(), Some((2, 4)));
    assert_eq!(parse_shard(" 1 / 1 ").ok(), Some((1, 1)));
    for bad in ["0/3", "4/3", "3", "a/b", "1/0", "-1/2", ""] {
        let error = parse_shard(bad).err().map(|e| e.to_string());
        assert!(
            error.as_deref().is_some_and(|e| e.contains("--shard")),
            "{bad}: {error:?}"
        );
    }
    for n in 1..=5 {
        for index in 0..23 {
            let owners: Vec<usize> = (1..=n).filter(|&k| in_shard(index, (k, n))).collect();
            assert_eq!(owners.len(), 1, "episode {index} of {n} shards: {owners:?}");
        }
        let sizes: Vec<usize> = (1..=n)
            .map(|k| (0..23).filter(|&i| in_shard(i, (k, n))).count())
            .collect();
        assert!(sizes.iter().max().unwrap_or(&0) - sizes.iter().min().unwrap_or(&0) <= 1);
    }
}

#[test]
fn the_episode_list_cycles_instances_bowls_and_seeds() -> Result<(), TaskError> {
    let options = BenchOptions {
        episodes: 7,
        ..BenchOptions::new(BenchTask::PickPlace)
    };
    let list = plan_episodes(&options)?;
    assert_eq!(list.len(), 14);
    let water: Vec<&Planned> = list
        .iter()
        .filter(|p| p.category == Category::WaterCup)
        .collect();
    let names: std::collections::BTreeSet<&str> =
        water.iter().map(|p| p.instance.as_str()).collect();
    // The test split's water cups, in turn.
    let pool: Vec<String> = all_instances()
        .into_iter()
        .filter(|o| o.category == Category::WaterCup && o.split == Split::Test)
        .map(|o| o.name)
        .collect();
    assert_eq!(names.len(), pool.len().min(7));
    assert_eq!(water[0].instance, water[pool.len()].instance);
    for (i, p) in list.iter().enumerate() {
        assert_eq!((p.index, p.seed), (i, episode_seed(options.seed, i)));
        assert!(p.bowl.is_none() && !p.distractors.contains(&p.instance));
    }
    // Pouring meets every bowl of the split and carries no distractors.
    let pour = plan_episodes(&BenchOptions {
        episodes: 12,
        categories: vec![Category::WaterCup],
        ..BenchOptions::new(BenchTask::Pour)
    })?;
    let bowls: std::collections::BTreeSet<&str> =
        pour.iter().filter_map(|p| p.bowl.as_deref()).collect();
    let all_bowls = all_instances()
        .into_iter()
        .filter(|o| o.category == Category::Bowl && o.split == Split::Test)
        .count();
    assert_eq!(bowls.len(), all_bowls);
    assert!(pour.iter().all(|p| p.distractors.is_empty()));
    // With cups times bowls episodes every cup meets every bowl, on the test split as on the
    // novel one, whose 100 episodes meet all of its bowls.
    for split in [Split::Test, Split::Novel] {
        let count = |category: Category| {
            all_instances()
                .into_iter()
                .filter(|o| o.category == category && o.split == split)
                .count()
        };
        let (cups, bowls) = (count(Category::WineCup), count(Category::Bowl));
        let pour = plan_episodes(&BenchOptions {
            episodes: cups * bowls,
            categories: vec![Category::WineCup],
            split,
            ..BenchOptions::new(BenchTask::Pour)
        })?;
        let pairs: std::collections::BTreeSet<(&str, &str)> = pour
            .iter()
            .filter_map(|p| Some((p.instance.as_str(), p.bowl.as_deref()?)))
            .collect();
        assert_eq!(pairs.len(), cups * bowls, "{split:?}");
        let hundred = plan_episodes(&BenchOptions {
            episodes: 100,
            categories: vec![Category::WineCup],
            split,
            ..BenchOptions::new(BenchTask::Pour)
        })?;
        let used: std::collections::BTreeSet<&str> =
            hundred.iter().filter_map(|p| p.bowl.as_deref()).collect();
        assert_eq!(used.len(), bowls, "{split:?}");
    }
    // Another seed, other episode seeds; the same seed, the same list.
    let again = plan_episodes(&options)?;
    assert_eq!(
        list.iter().map(|p| p.seed).collect::<Vec<_>>(),
        again.iter().map(|p| p.seed).collect::<Vec<_>>()
    );
    let other = plan_episodes(&BenchOptions { seed: 1, ..options })?;
    assert!(list.iter().zip(&other).all(|(a, b)| a.seed != b.seed));
    Ok(())
}

/// An episode result of `instance` that picked and then placed (or poured) as told.
fn result(
    index: usize,
    category: Category,
    instance: &str,
    pick: bool,
    stage: bool,
) -> EpisodeResult {
    EpisodeResult {
        index,
        seed: index as u64,
        category,
        instance: instance.into(),
        bowl: None,
        distractors: Vec::new(),
        outcome: EpisodeOutcome {
            pick_success: pick,
            place_success: Some(stage),
            ..EpisodeOutcome::default()
        },
        wall_secs: 1.0,
    }
}

/// The oracle's results document of `episodes` (seed 9, the default calibration error).
fn document(
    task: BenchTask,
    episodes: Vec<EpisodeResult>,
    categories: &[Category],
) -> ResultsDocument {
    ResultsDocument::new(
        task,
        PoseSource::Oracle,
        crate::CalibrationError::default(),
        9,
        episodes,
        categories,
    )
}

#[test]
fn the_results_document_counts_per_category_and_per_instance() {
    let episodes = vec![
        result(3, Category::WaterCup, "water_cup_b", true, false),
        result(0, Category::WaterCup, "water_cup_a", true, true),
        result(1, Category::WaterCup, "water_cup_a", false, false),
        result(2, Category::WaterCup, "water_cup_b", true, true),
        result(4, Category::WineCup, "wine_cup_a", true, true),
    ];
    let document = document(
        BenchTask::PickPlace,
        episodes,
        &[Category::WaterCup, Category::WineCup],
    );
    let indices: Vec<usize> = document.episodes.iter().map(|r| r.index).collect();
    assert_eq!(indices, [0, 1, 2, 3, 4]);
    let water = &document.summary["water_cup"];
    assert_eq!((water.pick.successes, water.pick.attempts), (3, 4));
    let place = water.place.as_ref().map(|r| (r.successes, r.attempts));
    assert_eq!(place, Some((2, 3)), "places count out of picks");
    assert!(water.pour.is_none());
    assert_eq!(water.pick.instances, 2);
    let a = &water.instances["water_cup_a"];
    assert_eq!((a.pick.successes, a.pick.attempts), (1, 2));
    let b = &water.instances["water_cup_b"];
    assert_eq!(
        b.place.as_ref().map(|r| (r.successes, r.attempts)),
        Some((1, 2))
    );
    let wine = &document.summary["wine_cup"];
    assert_eq!((wine.pick.successes, wine.pick.attempts), (1, 1));
    // The JSON reads back as the same document.
    let back: ResultsDocument = serde_json::from_value(document.to_json())
        .ok()
        .unwrap_or_else(|| panic!("results.json does not read back"));
    assert_eq!(back, document);
}

#[test]
fn merged_shards_make_the_document_of_the_whole_run() -> Result<(), TaskError> {
    let dir = std::env::temp_dir().join(format!("clearbench-merge-{}", std::process::id()));
    let all: Vec<EpisodeResult> = (0..6)
        .map(|i| {
            result(
                i,
                Category::WineCup,
                ["wine_cup_a", "wine_cup_b"][i % 2],
                i != 4,
                i % 3 != 0,
            )
        })
        .collect();
    let document = |episodes: Vec<EpisodeResult>, shard: Option<&str>| {
        let mut d = ResultsDocument::new(
            BenchTask::PickPlace,
            PoseSource::Oracle,
            crate::CalibrationError::default(),
            5,
            episodes,
            &[Category::WineCup],
        );
        d.shard = shard.map(String::from);
        d.to_json()
    };
    let mut shards = Vec::new();
    for k in 1..=3 {
        let part = dir.join(format!("shard{k}"));
        fs::create_dir_all(&part).map_err(|e| TaskError::Output(e.to_string()))?;
        let mine = all
            .iter()
            .filter(|r| in_shard(r.index, (k, 3)))
            .cloned()
            .collect();
        write_atomically(
            &part.join("results.json"),
            &document(mine, Some(&format!("{k}/3"))),
        )?;
        shards.push(part);
    }
    let merged = merge_results(&shards, &dir.join("merged"))?;
    assert_eq!(merged, document(all, None));
    // A shard of another run is refused, naming it.
    let stranger = dir.join("stranger");
    fs::create_dir_all(&stranger).map_err(|e| TaskError::Output(e.to_string()))?;
    let mut other: ResultsDocument = serde_json::from_value(document(vec![], None))
        .map_err(|e| TaskError::Input(e.to_string()))?;
    other.seed = 6;
    write_atomically(&stranger.join("results.json"), &other.to_json())?;
    shards.push(stranger.clone());
    let error = merge_results(&shards, &dir.join("merged2"))
        .err()
        .map(|e| e.to_string());
    assert!(error.is_some_and(|e| e.contains("stranger")));
    let _ = fs::remove_dir_all(&dir);
    Ok(())
}

#[test]
fn another_sensor_or_other_weights_make_another_run() {
    let transnet = PoseSource::Transnet {
        masks: Masks::Predicted,
    };
    let base = BenchOptions {
        pose_source: transnet,
        ..BenchOptions::new(BenchTask::PickPlace)
    };
    let d415 = DepthProfile::D415(clearbench_sim::render::stereo::StereoParams::default());
    let variants = [
        BenchOptions {
            sensor: d415,
            ..base.clone()
        },
        BenchOptions {
            pose_weights: Some(PathBuf::from("out/stage2-other")),
            ..base.clone()
        },
        BenchOptions {
            stage1_weights: Some(PathBuf::from("out/stage1-other")),
            ..base.clone()
        },
        BenchOptions {
            segmentation_weights: Some(PathBuf::from("out/segmentation-other")),
            ..base.clone()
        },
        BenchOptions {
            pose_source: PoseSource::Baseline {
                masks: Masks::Predicted,
            },
            ..base.clone()
        },
    ];
    assert_eq!(run_identity(&base), run_identity(&base.clone()));
    for other in &variants {
        assert_ne!(run_identity(&base), run_identity(other));
    }
    // The sensor's own weights, and the renderer's masks need no segmentation.
    let own = network_weights(&base).unwrap_or_else(|| panic!("TransNet loads weights"));
    // Recorded as the assets' own, wherever the checkout is.
    assert_eq!(own.pose, Path::new("assets/weights/stage2"));
    assert_eq!(own.stage1, Path::new("assets/weights/stage1"));
    assert!(own.segmentation.is_some());
    let truth = BenchOptions {
        sensor: d415,
        pose_source: PoseSource::Transnet {
            masks: Masks::Truth,
        },
        ..base.clone()
    };
    let own = network_weights(&truth).unwrap_or_else(|| panic!("TransNet loads weights"));
    assert!(own.pose.ends_with("weights/stage2-d415"));
    assert_eq!(own.segmentation, None);
    assert_eq!(network_weights(&BenchOptions::new(BenchTask::Pour)), None);
}

#[test]
fn the_speed_line_gives_each_categorys_median_real_time_factor() {
    let timed = |index, category, sim_secs, wall_secs| {
        let mut episode = result(index, category, "cup", true, true);
        episode.outcome.sim_secs = sim_secs;
        episode.wall_secs = wall_secs;
        episode
    };
    let episodes = vec![
        timed(0, Category::WaterCup, 20.0, 2.0),
        timed(1, Category::WaterCup, 30.0, 1.0),
        timed(2, Category::WaterCup, 12.0, 1.0),
        timed(3, Category::WineCup, 10.0, 1.0),
        timed(4, Category::WineCup, 30.0, 1.0),
        // Not timed: left out.
        timed(5, Category::WineCup, 10.0, 0.0),
    ];
    let categories = [Category::WaterCup, Category::WineCup];
    let line = speed_summary(&document(BenchTask::Pour, episodes, &categories).to_json());
    assert_eq!(
        line.as_deref(),
        Some(
            "Speed: 5 episodes in 6.0 s of episode wall time; real time per episode, median \
             (range): water_cup 12.0x (10.0–30.0), wine_cup 30.0x (10.0–30.0)\n"
        )
    );
    let empty = document(BenchTask::Pour, Vec::new(), &categories);
    assert_eq!(speed_summary(&empty.to_json()), None);
    assert_eq!(speed_summary(&serde_json::json!({"task": 3})), None);
}

fn planned(index: usize) -> Planned {
    Planned {
        index,
        seed: index as u64,
        category: Category::WaterCup,
        instance: format!("cup {index}"),
        bowl: None,
        distractors: Vec::new(),
    }
}

#[test]
fn workers_return_results_in_the_list_order_and_the_first_error() {
    let list: Vec<Planned> = (0..23).map(planned).collect();
    for jobs in [1, 2, 3, 40] {
        let seen = Mutex::new(Vec::new());
        let results = in_workers(&list, jobs, |p, renderer| {
            // Each worker lends its episodes one renderer, free between them.
            assert!(renderer.try_lock().is_ok());
            seen.lock().map(|mut s| s.push(p.index)).ok();
            Ok(p.index * 10)
        });
        let expected: Vec<usize> = (0..23).map(|k| k * 10).collect();
        assert_eq!(results.ok(), Some(expected), "{jobs} jobs");
        let mut seen = seen.into_inner().unwrap_or_default();
        seen.sort_unstable();
        assert_eq!(
            seen,
            (0..23).collect::<Vec<_>>(),
            "each item once, {jobs} jobs"
        );
    }
    let failing = in_workers(&list, 2, |p, _| match p.index {
        7 | 12 => Err(TaskError::Usage(format!("item {}", p.index))),
        k => Ok(k),
    });
    assert!(
        matches!(&failing, Err(TaskError::Usage(m)) if m == "item 7"),
        "{failing:?}"
    );
    assert_eq!(in_workers(&[], 2, |p, _| Ok(p.index)).ok(), Some(vec![]));
}
