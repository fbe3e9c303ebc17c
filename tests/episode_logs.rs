//! Episode logs read back: the MCAP's channels, schemas and message counts (mcap crate
//! reader), the `.rrd`'s entity paths (Rerun's decoder), `view` replaying an MCAP into a
//! recording, an MCAP of a process killed mid-episode, and bad input to `view` and `episode`.

use std::collections::{BTreeMap, BTreeSet};
use std::io::BufReader;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use clearbench_sim::objects::Category;
use clearbench_tasks::record::{EpisodeLog, LOG_RATE_HZ, MCAP_TOPICS};
use clearbench_tasks::{BenchOptions, BenchTask, ViewTarget, replay_mcap, run_one};
use foxglove::Decode;

type Result<T> = std::result::Result<T, Box<dyn std::error::Error>>;

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("clearbench-logs-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    dir
}

/// Episode 0 of the one-water-cup list of `task`, seed 0, oracle poses.
fn options(task: BenchTask) -> BenchOptions {
    BenchOptions {
        episodes: 1,
        categories: vec![Category::WaterCup],
        ..BenchOptions::new(task)
    }
}

/// Per topic: schema name and message count, from the file's summary.
fn mcap_channels(path: &Path) -> Result<BTreeMap<String, (String, u64)>> {
    let bytes = std::fs::read(path)?;
    let summary = mcap::Summary::read(&bytes)?.ok_or("no summary")?;
    let stats = summary.stats.ok_or("no statistics")?;
    Ok(summary
        .channels
        .values()
        .map(|c| {
            let schema = c.schema.as_ref().map_or(String::new(), |s| s.name.clone());
            let count = stats
                .channel_message_counts
                .get(&c.id)
                .copied()
                .unwrap_or(0);
            (c.topic.clone(), (schema, count))
        })
        .collect())
}

/// The messages of `topic`, decoded.
fn messages<T: Decode>(path: &Path, topic: &str) -> Result<Vec<(u64, T)>>
where
    T::Error: 'static,
{
    let bytes = std::fs::read(path)?;
    let mut out = Vec::new();
    for m in mcap::MessageStream::new(&bytes)? {
        let m = m?;
        if m.channel.topic == topic {
            out.push((m.log_time, T::decode(&m.data[..])?));
        }
    }
    Ok(out)
}

/// The entity paths of a `.rrd`, without the leading `/`.
fn rrd_entities(path: &Path) -> Result<BTreeSet<String>> {
    use rerun::external::re_log_encoding::DecoderApp;
    use rerun::log::{Chunk, LogMsg};
    let reader = BufReader::new(std::fs::File::open(path)?);
    let mut entities = BTreeSet::new();
    for msg in DecoderApp::decode_eager(reader)? {
        if let LogMsg::ArrowMsg(_, arrow) = msg? {
            let chunk = Chunk::from_arrow_msg(&arrow)?;
            entities.insert(
                chunk
                    .entity_path()
                    .to_string()
                    .trim_start_matches('/')
                    .to_owned(),
            );
        }
    }
    Ok(entities)
}

/// Entities every pick-and-place recording holds.
fn expected_entities(instance: &str) -> Vec<String> {
    [
        "world/robot/base_link",
        "world/robot/gripper_link",
        "world/robot/r_gripper_finger_link",
        "world/table",
        "world/camera",
        "world/camera/image",
        "world/camera/image/rgb",
        "world/camera/image/depth",
        "world/camera/points",
        "world/camera/completed_points",
        "world/boxes/truth",
        "world/boxes/estimate",
        "joints",
        "gripper/width_m",
        "events",
    ]
    .iter()
    .map(|s| (*s).to_owned())
    .chain([format!("world/objects/{instance}")])
    .collect()
}

#[test]
fn a_logged_pick_and_place_reads_back_from_mcap_and_rrd() -> Result<()> {
    let dir = scratch("pick");
    let log = EpisodeLog {
        mcap: Some(dir.join("episode.mcap")),
        rrd: Some(dir.join("episode.rrd")),
        ..EpisodeLog::none()
    };
    let result = run_one(&options(BenchTask::PickPlace), 0, &log)?;
    assert!(result.outcome.pick_success, "{result:?}");

    // Channels and schemas are exactly the documented ones.
    let channels = mcap_channels(&dir.join("episode.mcap"))?;
    let schemas: BTreeMap<&str, &str> = channels
        .iter()
        .map(|(t, (s, _))| (t.as_str(), s.as_str()))
        .collect();
    assert_eq!(schemas, MCAP_TOPICS.into_iter().collect::<BTreeMap<_, _>>());
    let count = |topic: &str| channels[topic].1;
    // One camera frame, when the robot looks at the table with its arm tucked.
    for topic in [
        "/camera/rgb",
        "/camera/depth",
        "/camera/calibration",
        "/camera/points",
        "/camera/completed_points",
    ] {
        assert_eq!(count(topic), 1, "{topic}");
    }
    // A state sample every 1/30 s of simulated time, and one more at the end; the camera's
    // transforms come on top.
    let samples = count("/joint_states") as f64;
    let expected = result.outcome.sim_secs * LOG_RATE_HZ;
    assert!(
        (samples - expected).abs() <= 4.0,
        "{samples} samples for {} s",
        result.outcome.sim_secs
    );
    assert_eq!(count("/tf"), count("/joint_states") + 1);
    // Boxes at the one look, with the frame that perception saw.
    assert_eq!(count("/objects/truth"), 1);
    assert_eq!(count("/objects/estimate"), 1);

    // The events tell the story, in order, and end with the outcome.
    let events: Vec<String> =
        messages::<foxglove::messages::Log>(&dir.join("episode.mcap"), "/events")?
            .into_iter()
            .map(|(_, l)| l.message)
            .collect();
    let phases = [
        "phase: perceive",
        "phase: raise arm",
        "phase: close gripper",
        "phase: lift",
        "phase: release",
    ];
    let positions: Vec<usize> = phases
        .iter()
        .map(|p| {
            events
                .iter()
                .position(|e| e == p)
                .ok_or(format!("no {p:?} in {events:?}"))
        })
        .collect::<std::result::Result<_, _>>()?;
    assert!(positions.windows(2).all(|w| w[0] < w[1]), "{events:?}");
    let last = events.last().ok_or("no events")?;
    assert_eq!(
        Some(last == "outcome: success"),
        result.outcome.place_success,
        "{last} vs {result:?}"
    );

    // Images: the frame perception saw, at the sensor's 640×480, with raw depth in metres.
    let images =
        messages::<foxglove::messages::RawImage>(&dir.join("episode.mcap"), "/camera/depth")?;
    let (_, depth) = &images[0];
    assert_eq!(
        (depth.width, depth.height, depth.encoding.as_str()),
        (640, 480, "32FC1")
    );
    let metres: Vec<f32> = depth
        .data
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    let valid = metres.iter().filter(|&&d| d > 0.3 && d < 3.0).count();
    assert!(
        valid > metres.len() / 2,
        "{valid} of {} valid depths",
        metres.len()
    );
    // Stamps are simulated time, never decreasing.
    let stamps: Vec<u64> =
        messages::<foxglove::messages::FrameTransforms>(&dir.join("episode.mcap"), "/tf")?
            .into_iter()
            .map(|(t, _)| t)
            .collect();
    assert!(stamps.windows(2).all(|w| w[0] <= w[1]));
    assert!((*stamps.last().ok_or("no tf")? as f64 * 1e-9 - result.outcome.sim_secs).abs() < 0.05);

    // Stage 1's completed depth of the target lies on it: the points' centroid is within the
    // cup's radius of its true centre (they sample the side facing the camera).
    let file = dir.join("episode.mcap");
    let (_, cloud) = messages::<foxglove::messages::PointCloud>(&file, "/camera/completed_points")?
        .into_iter()
        .next()
        .ok_or("no completed points")?;
    let camera = messages::<foxglove::messages::FrameTransforms>(&file, "/tf")?
        .into_iter()
        .find_map(|(_, tf)| {
            tf.transforms
                .into_iter()
                .find(|f| f.child_frame_id == "head_camera_rgb_optical_frame")
        })
        .ok_or("no camera transform")?;
    let (t, q) = (
        camera.translation.ok_or("no translation")?,
        camera.rotation.ok_or("no rotation")?,
    );
    let world_from_camera = nalgebra::Isometry3::from_parts(
        nalgebra::Translation3::new(t.x, t.y, t.z),
        nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q.w, q.x, q.y, q.z)),
    );
    let (_, truth) = messages::<foxglove::messages::SceneUpdate>(&file, "/objects/truth")?
        .into_iter()
        .next()
        .ok_or("no truth")?;
    let target = truth
        .entities
        .iter()
        .find(|e| e.id == format!("truth/{}", result.instance))
        .and_then(|e| e.cubes.first()?.pose?.position)
        .ok_or("no target box")?;
    let points: Vec<nalgebra::Point3<f64>> = cloud
        .data
        .chunks_exact(16)
        .map(|p| {
            let f = |o: usize| f32::from_le_bytes([p[o], p[o + 1], p[o + 2], p[o + 3]]) as f64;
            world_from_camera * nalgebra::Point3::new(f(0), f(4), f(8))
        })
        .collect();
    assert!(points.len() > 50, "{} completed points", points.len());
    let centroid = points
        .iter()
        .fold(nalgebra::Vector3::zeros(), |a, p| a + p.coords)
        / points.len() as f64;
    let off = (centroid - nalgebra::Vector3::new(target.x, target.y, target.z)).norm();
    println!(
        "completed depth: {} points, centroid {:.1} cm from the centre",
        points.len(),
        off * 100.0
    );
    assert!(off < 0.05, "centroid {off:.3} m from the target's centre");

    let entities = rrd_entities(&dir.join("episode.rrd"))?;
    for entity in expected_entities(&result.instance) {
        assert!(
            entities.contains(&entity),
            "{entity} missing from {entities:?}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
    Ok(())
}

#[test]
fn view_replays_a_pour_mcap_into_a_recording() -> Result<()> {
    let dir = scratch("pour");
    let mcap = dir.join("pour.mcap");
    let log = EpisodeLog {
        mcap: Some(mcap.clone()),
        ..EpisodeLog::none()
    };
    let result = run_one(&options(BenchTask::Pour), 0, &log)?;
    let channels = mcap_channels(&mcap)?;
    // The water is a sphere list in every state sample.
    let water = messages::<foxglove::messages::SceneUpdate>(&mcap, "/scene")?
        .into_iter()
        .filter(|(_, u)| {
            u.entities
                .iter()
                .any(|e| e.id == "water" && e.spheres.len() == 40)
        })
        .count() as u64;
    assert!(
        water + 10 >= channels["/joint_states"].1,
        "{water} water updates"
    );

    let out = dir.join("pour.rrd");
    let summary = replay_mcap(&mcap, &ViewTarget::File(out.clone()), false)?;
    let total: u64 = channels.values().map(|(_, n)| n).sum();
    assert_eq!(summary.messages as u64, total);
    assert_eq!(summary.camera_frames, 1);
    assert!((summary.end_secs - result.outcome.sim_secs).abs() < 0.05);
    let entities = rrd_entities(&out)?;
    for entity in [
        "world/water",
        "world/camera/image/rgb",
        "world/boxes/estimate",
        "events",
    ] {
        assert!(
            entities.contains(entity),
            "{entity} missing from {entities:?}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
    Ok(())
}

fn clearbench() -> Command {
    Command::new(env!("CARGO_BIN_EXE_clearbench"))
}

#[test]
fn an_mcap_of_a_killed_episode_is_readable_up_to_its_last_chunk() -> Result<()> {
    let dir = scratch("killed");
    let mcap = dir.join("killed.mcap");
    let mut child = clearbench()
        .args(["episode", "pour", "--objects", "water_cup", "--mcap"])
        .arg(&mcap)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()?;
    // Kill it (SIGKILL: no unwinding, no destructors) once the first camera frame's chunks
    // are on disk.
    let start = Instant::now();
    loop {
        let size = std::fs::metadata(&mcap).map_or(0, |m| m.len());
        if size > 300_000 {
            break;
        }
        assert!(
            child.try_wait()?.is_none(),
            "the episode ended before it was killed"
        );
        assert!(start.elapsed() < Duration::from_secs(120), "no MCAP growth");
        std::thread::sleep(Duration::from_millis(2));
    }
    assert!(
        child.try_wait()?.is_none(),
        "the episode ended before it was killed"
    );
    child.kill()?;
    child.wait()?;

    let bytes = std::fs::read(&mcap)?;
    assert!(
        !bytes.ends_with(b"\x89MCAP0\r\n"),
        "a killed process wrote a footer"
    );
    let options = enumset::EnumSet::only(mcap::read::Options::IgnoreEndMagic);
    let mut topics = BTreeMap::<String, usize>::new();
    for m in mcap::MessageStream::new_with_options(&bytes, options)? {
        let Ok(m) = m else { break };
        *topics.entry(m.channel.topic.clone()).or_default() += 1;
    }
    assert!(
        topics.get("/scene").copied().unwrap_or(0) >= 1,
        "{topics:?}"
    );
    assert!(topics.get("/tf").copied().unwrap_or(0) >= 5, "{topics:?}");

    // `view` refuses the cut file with one clear line, and replays it with --partial.
    let refused = clearbench().arg("view").arg(&mcap).output()?;
    assert_eq!(refused.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert!(
        stderr.contains("truncated") && stderr.contains("killed.mcap"),
        "{stderr}"
    );
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    let partial = clearbench()
        .arg("view")
        .arg(&mcap)
        .arg("--partial")
        .arg("--out")
        .arg(dir.join("killed.rrd"))
        .output()?;
    assert!(
        partial.status.success(),
        "{}",
        String::from_utf8_lossy(&partial.stderr)
    );
    assert!(rrd_entities(&dir.join("killed.rrd"))?.contains("world/table"));
    let _ = std::fs::remove_dir_all(&dir);
    Ok(())
}

#[test]
fn bad_files_and_flags_of_view_and_episode_are_one_error_line() -> Result<()> {
    let dir = scratch("bad");
    let text = dir.join("notes.mcap");
    std::fs::write(&text, "not an mcap file\n")?;
    let empty = dir.join("empty.mcap");
    std::fs::write(&empty, b"")?;
    for (file, says) in [
        (dir.join("missing.mcap"), "cannot read"),
        (text, "not an MCAP file"),
        (empty, "not an MCAP file"),
    ] {
        let out = clearbench()
            .arg("view")
            .arg(&file)
            .arg("--out")
            .arg(dir.join("x.rrd"))
            .output()?;
        assert_eq!(out.status.code(), Some(2), "{}", file.display());
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(stderr.contains(says), "{stderr}");
        assert!(stderr.contains(&*file.to_string_lossy()), "{stderr}");
        assert_eq!(stderr.lines().count(), 1, "{stderr}");
    }
    // `episode` with an index past the list, or a log it cannot write.
    for (args, says) in [
        (
            vec!["episode", "pick-place", "--episodes", "1", "--episode", "7"],
            "--episode 7",
        ),
        (
            vec!["episode", "pick-place", "--mcap", "/proc/clearbench/e.mcap"],
            "/proc/clearbench/e.mcap",
        ),
    ] {
        let out = clearbench().args(&args).output()?;
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(stderr.contains(says), "{stderr}");
        assert_eq!(stderr.lines().count(), 1, "{stderr}");
    }
    let _ = std::fs::remove_dir_all(&dir);
    Ok(())
}

#[test]
fn a_recorder_dropped_by_a_panic_leaves_a_finished_mcap() -> Result<()> {
    use clearbench_robot::{PackagePath, UrdfDocument};
    use clearbench_sim::{ObjectPlacement, SimWorld, WorldSpec};
    use clearbench_tasks::record::Recorder;

    let dir = scratch("panic");
    let mcap = dir.join("panic.mcap");
    let doc = UrdfDocument::load(
        &clearbench_tasks::default_fetch_urdf(),
        &PackagePath::default(),
    )?;
    let model = doc.model()?;
    let spec = WorldSpec {
        robot: Some((doc, model.zero_configuration())),
        objects: vec![ObjectPlacement {
            instance: "water_cup_09".into(),
            world_from_object: None,
        }],
        ..Default::default()
    };
    let mut world = SimWorld::new(spec, 2)?;
    let log = EpisodeLog {
        mcap: Some(mcap.clone()),
        ..EpisodeLog::none()
    };
    let recorder =
        Recorder::open(&log, "panicking episode", &mut world, &model)?.ok_or("no recorder")?;
    let unwound = std::panic::catch_unwind(std::panic::AssertUnwindSafe(move || {
        let mut recorder = recorder;
        for _ in 0..24 {
            world.step();
            recorder.tick(&mut world);
        }
        panic!("an episode's bug");
    }));
    assert!(unwound.is_err());
    // The file has its summary and footer, and the last event says what happened.
    let channels = mcap_channels(&mcap)?;
    assert!(channels["/tf"].1 >= 2, "{channels:?}");
    let events: Vec<String> = messages::<foxglove::messages::Log>(&mcap, "/events")?
        .into_iter()
        .map(|(_, l)| l.message)
        .collect();
    assert_eq!(
        events.last().map(String::as_str),
        Some("the episode panicked")
    );
    let _ = std::fs::remove_dir_all(&dir);
    Ok(())
}
