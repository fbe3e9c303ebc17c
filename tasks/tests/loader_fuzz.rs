//! The loaders survive damaged files: 1000 seeded random mutations each of the shipped Fetch
//! URDF, a weights config, a weights file, a dataset image folder and its `dataset.json`, and
//! an episode's MCAP log replayed by `view`, never panic or hang, and every error they give
//! names the file it is about.

use std::path::{Path, PathBuf};

use clearbench_perception::inference::CategoryHead;
use clearbench_perception::inference::Segmenter;
use clearbench_perception::inference::load_consistency;
use clearbench_perception::inference::load_stage2;
use clearbench_perception::{DatasetInfo, Device, RgbdImage};
use clearbench_robot::{PackagePath, UrdfDocument};
use clearbench_sim::objects::Category;
use clearbench_sim::objects::Split;
use clearbench_sim::render::{CameraSpec, DepthProfile};
use clearbench_tasks::record::EpisodeLog;
use clearbench_tasks::{
    BenchOptions, BenchTask, DatasetOptions, ViewTarget, generate_dataset, replay_mcap, run_one,
};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestCaseError, TestRng, TestRunner};

/// Mutations per file.
const CASES: u32 = 1000;

/// Words that text formats choke on: special numbers, markup and quoting pieces, a NUL, a
/// multi-byte character.
const TOKENS: [&str; 16] = [
    "NaN",
    "inf",
    "-inf",
    "-1",
    "0",
    "1e309",
    "99999999999999999999",
    "<",
    ">",
    "\"",
    "/>",
    "</joint>",
    "<link name=\"base_link\"/>",
    "{\"",
    "\0",
    "é",
];

/// One edit of a file's bytes; positions are taken modulo the file's length.
#[derive(Clone, Debug)]
enum Edit {
    Set(usize, u8),
    Insert(usize, u8),
    Remove(usize),
    Token(usize, usize),
    Repeat(usize, usize),
    Truncate(usize),
}

fn edits() -> impl Strategy<Value = Vec<Edit>> {
    let edit = prop_oneof![
        4 => (any::<usize>(), any::<u8>()).prop_map(|(at, b)| Edit::Set(at, b)),
        2 => (any::<usize>(), any::<u8>()).prop_map(|(at, b)| Edit::Insert(at, b)),
        2 => any::<usize>().prop_map(Edit::Remove),
        3 => (any::<usize>(), 0..TOKENS.len()).prop_map(|(at, t)| Edit::Token(at, t)),
        1 => (any::<usize>(), 1usize..64).prop_map(|(at, n)| Edit::Repeat(at, n)),
        1 => any::<usize>().prop_map(Edit::Truncate),
    ];
    prop::collection::vec(edit, 1..6)
}

/// `original` with `edits` applied, positions within its first `window` bytes.
fn mutate(original: &[u8], edits: &[Edit], window: usize) -> Vec<u8> {
    let mut bytes = original.to_vec();
    for edit in edits {
        let len = bytes.len().min(window).max(1);
        match *edit {
            Edit::Set(at, b) if !bytes.is_empty() => bytes[at % len] = b,
            Edit::Insert(at, b) => bytes.insert((at % (len + 1)).min(bytes.len()), b),
            Edit::Remove(at) if !bytes.is_empty() => {
                bytes.remove(at % len);
            }
            Edit::Token(at, t) => {
                let at = (at % (len + 1)).min(bytes.len());
                bytes.splice(at..at, TOKENS[t].bytes());
            }
            Edit::Repeat(at, n) if !bytes.is_empty() => {
                let start = at % len;
                let span: Vec<u8> = bytes[start..(start + n).min(bytes.len())].to_vec();
                bytes.splice(start..start, span);
            }
            Edit::Truncate(at) => bytes.truncate(at % (len + 1)),
            Edit::Set(..) | Edit::Remove(_) | Edit::Repeat(..) => {}
        }
    }
    bytes
}

/// A seeded runner of [`CASES`] cases, the same on every run.
fn runner(seed: u8) -> TestRunner {
    let config = Config {
        cases: CASES,
        failure_persistence: None,
        ..Config::default()
    };
    TestRunner::new_with_rng(
        config,
        TestRng::from_seed(RngAlgorithm::ChaCha, &[seed; 32]),
    )
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("clearbench-fuzz-{name}-{}", std::process::id()));
    std::fs::remove_dir_all(&dir).ok();
    std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    dir
}

fn read(path: &Path) -> Vec<u8> {
    std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn write(path: &Path, bytes: &[u8]) -> Result<(), TestCaseError> {
    std::fs::write(path, bytes).map_err(|e| TestCaseError::fail(format!("{}: {e}", path.display())))
}

/// Fails the case unless `result` is fine or an error whose message holds `name`.
fn names<T, E: std::fmt::Display>(result: Result<T, E>, name: &str) -> Result<(), TestCaseError> {
    match result {
        Ok(_) => Ok(()),
        Err(e) if e.to_string().contains(name) => Ok(()),
        Err(e) => Err(TestCaseError::fail(format!("`{e}` does not name {name}"))),
    }
}

/// Runs `check` on [`CASES`] mutations of the file `path`, restoring it afterwards.
fn fuzz_file(seed: u8, path: &Path, window: usize, check: impl Fn() -> Result<(), TestCaseError>) {
    let original = read(path);
    let result = runner(seed).run(&edits(), |edits| {
        write(path, &mutate(&original, &edits, window))?;
        check()
    });
    std::fs::write(path, &original).ok();
    if let Err(failure) = result {
        panic!("{}: {failure}", path.display());
    }
}

#[test]
fn damaged_urdfs_give_errors_naming_the_file() {
    let dir = temp("urdf");
    let urdf = dir.join("fetch.urdf");
    let shipped =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../assets/robots/fetch/fetch.urdf");
    std::fs::copy(&shipped, &urdf).unwrap_or_else(|e| panic!("{e}"));
    let packages = PackagePath::new([dir.clone()]);
    fuzz_file(1, &urdf, usize::MAX, || {
        let loaded = UrdfDocument::load(&urdf, &packages).and_then(|doc| doc.model());
        names(loaded, "fetch.urdf")
    });
    std::fs::remove_dir_all(&dir).ok();
}

/// The shipped weights in `assets/weights/sub` copied into a temporary folder.
fn weights_copy(name: &str, sub: &str) -> PathBuf {
    let dir = temp(name);
    let shipped = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../assets/weights")
        .join(sub);
    let entries =
        std::fs::read_dir(&shipped).unwrap_or_else(|e| panic!("{}: {e}", shipped.display()));
    for entry in entries.flatten() {
        std::fs::copy(entry.path(), dir.join(entry.file_name()))
            .unwrap_or_else(|e| panic!("{}: {e}", entry.path().display()));
    }
    dir
}

#[test]
fn damaged_weights_configs_give_errors_naming_the_file() {
    let dir = weights_copy("config", "stage2");
    let device = Device::default();
    fuzz_file(2, &dir.join("pose.json"), usize::MAX, || {
        names(load_stage2(&dir, &device), "pose.")
    });
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn damaged_weights_files_give_errors_naming_the_file() {
    let dir = weights_copy("weights", "segmentation");
    let device = Device::default();
    // The header (names, shapes, offsets) is where a damaged byte matters; the tensors' data
    // past it load as other numbers. The category head is the smallest of the weights.
    fuzz_file(3, &dir.join("classifier.bpk"), 4096, || {
        names(CategoryHead::load(&dir, &device), "classifier.bpk")
    });
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn damaged_group_norm_network_configs_give_errors_naming_the_file() {
    let device = Device::default();
    let dir = weights_copy("groupnorm", "segmentation");
    fuzz_file(4, &dir.join("classifier.json"), usize::MAX, || {
        names(CategoryHead::load(&dir, &device), "classifier.")
    });
    fuzz_file(5, &dir.join("segmentation.json"), usize::MAX, || {
        names(Segmenter::load(&dir, &device), "segmentation.")
    });
    std::fs::remove_dir_all(&dir).ok();
    let dir = weights_copy("groupnorm-stage1", "stage1");
    fuzz_file(6, &dir.join("consistency.json"), usize::MAX, || {
        names(load_consistency(&dir, &device), "consistency.")
    });
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn damaged_dataset_images_give_errors_naming_the_file() -> Result<(), Box<dyn std::error::Error>> {
    let out = temp("dataset");
    // One small image: the reader's checks do not depend on the size.
    let full = CameraSpec::default();
    let (sx, sy) = (80.0 / full.width_px as f64, 60.0 / full.height_px as f64);
    let camera = CameraSpec {
        width_px: 80,
        height_px: 60,
        fx: full.fx * sx,
        fy: full.fy * sy,
        cx: full.cx * sx,
        cy: full.cy * sy,
    };
    generate_dataset(&DatasetOptions {
        out: out.clone(),
        images: 1,
        split: Split::Test,
        seed: 5,
        jobs: 1,
        profile: DepthProfile::L515,
        camera,
    })?;
    let image = DatasetInfo::image_dir(&out, 0);
    let files = [
        "meta.json",
        "rgb.png",
        "depth_raw.png",
        "depth_gt.png",
        "normals.png",
        "instance.png",
        "category.png",
    ];
    let originals: Vec<Vec<u8>> = files.iter().map(|f| read(&image.join(f))).collect();
    // Each case damages one file; a damaged meta.json may fault another file of the folder,
    // so the error must name the image's folder (and the file it tripped on).
    let folder = image.display().to_string();
    let result = runner(10).run(&(0..files.len(), edits()), |(k, edits)| {
        let path = image.join(files[k]);
        write(&path, &mutate(&originals[k], &edits, usize::MAX))?;
        let checked = names(RgbdImage::read(&image), &folder);
        write(&path, &originals[k])?;
        checked
    });
    if let Err(failure) = result {
        panic!("{folder}: {failure}");
    }
    fuzz_file(20, &out.join("dataset.json"), usize::MAX, || {
        names(DatasetInfo::read(&out), "dataset.json")
    });
    std::fs::remove_dir_all(&out).ok();
    Ok(())
}

/// Longest a replay of a damaged log may take before the test calls it a hang, s (a whole
/// one takes well under one).
const REPLAY_LIMIT_SECS: u64 = 20;

#[test]
fn damaged_episode_logs_give_errors_naming_the_file() -> Result<(), Box<dyn std::error::Error>> {
    let dir = temp("mcap");
    let mcap = dir.join("episode.mcap");
    // A short log: the first 1.5 s of a pick-and-place (the look, its frame and the first
    // states), ended by the budget.
    let options = BenchOptions {
        episodes: 1,
        categories: vec![Category::WaterCup],
        budget_secs: 1.5,
        ..BenchOptions::new(BenchTask::PickPlace)
    };
    let log = EpisodeLog {
        mcap: Some(mcap.clone()),
        ..EpisodeLog::none()
    };
    run_one(&options, 0, &log)?;
    let rrd = dir.join("replay.rrd");
    let whole = replay_mcap(&mcap, &ViewTarget::File(rrd.clone()), false)?;
    assert!(whole.camera_frames == 1 && whole.messages > 40, "{whole:?}");
    fuzz_file(30, &mcap, usize::MAX, || {
        let (path, target) = (mcap.clone(), ViewTarget::File(rrd.clone()));
        let (done, result) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let replayed = replay_mcap(&path, &target, true).map_err(|e| e.to_string());
            done.send(replayed).ok();
        });
        match result.recv_timeout(std::time::Duration::from_secs(REPLAY_LIMIT_SECS)) {
            Ok(replayed) => names(replayed, "episode.mcap"),
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => Err(TestCaseError::fail(format!(
                "the replay hung (over {REPLAY_LIMIT_SECS} s)"
            ))),
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
                Err(TestCaseError::fail("the replay panicked"))
            }
        }
    });
    std::fs::remove_dir_all(&dir).ok();
    Ok(())
}
