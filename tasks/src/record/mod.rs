//! Episode logs: an MCAP file with the Foxglove well-known schemas, and a Rerun recording.
//!
//! A [`Recorder`] rides along with an episode. The arm controller hands it the world after
//! every control tick and it samples the state at [`LOG_RATE_HZ`] of simulated time: the
//! transforms of the robot's links, the objects and the water, the joint states and the
//! gripper opening. The episode adds what happens between ticks: the head camera's frame when
//! the robot looks (RGB, raw depth, calibration, the sensor's point cloud), the ground-truth
//! and estimated object boxes, and task events (phase changes, outcome, failure reason).
//! Everything is stamped with simulated time.
//!
//! Each format is a [`Sink`]. The MCAP is written chunk by chunk, so that a process killed
//! mid-episode leaves a file readable up to its last chunk; a recorder dropped while its
//! episode unwinds from a panic still finishes its files.

mod mcap_log;
mod rrd_log;

use std::path::{Path, PathBuf};

use clearbench_robot::RobotModel;
use clearbench_robot::fetch::FINGER_LINKS;
use clearbench_sim::objects::Category;
use clearbench_sim::render::{Frame, LinkMesh, robot_visual_meshes};
use clearbench_sim::{SimWorld, TableSpec};
use nalgebra::{Isometry3, Point3};

pub use mcap_log::{CATEGORY_KEY, MCAP_TOPICS, McapSink, WORLD_FRAME};
pub use rrd_log::{RrdSink, TIMELINE};

use clearbench_perception::core::compute_device;
use clearbench_perception::inference::load_consistency;
use clearbench_perception::{PATCH_SIZE, Patch, Stage1, Stage1Input};

use crate::{TaskError, frame_to_image};

/// State samples (transforms, joints, gripper) per second of simulated time.
pub const LOG_RATE_HZ: f64 = 30.0;

/// Where one episode's logs go; both `None` logs nothing.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EpisodeLog {
    /// An MCAP file (Foxglove schemas, protobuf, zstd chunks).
    pub mcap: Option<PathBuf>,
    /// A Rerun recording (`.rrd`).
    pub rrd: Option<PathBuf>,
    /// Stream a Rerun recording to a viewer spawned from PATH.
    pub viewer: bool,
    /// Time the episode by stage (Rapier's counters, the looks, the rest) into
    /// [`EpisodeOutcome::profile`](crate::EpisodeOutcome::profile).
    pub profile: bool,
}

impl EpisodeLog {
    /// Logs nothing.
    pub fn none() -> Self {
        Self::default()
    }

    /// Streams to a Rerun viewer spawned from PATH.
    pub fn spawn_viewer() -> Self {
        Self {
            viewer: true,
            ..Self::default()
        }
    }

    /// The files of episode `index` in the folders `mcap_dir` and `rrd_dir`:
    /// `episode-00042.mcap` and `episode-00042.rrd`.
    pub fn in_dirs(mcap_dir: Option<&Path>, rrd_dir: Option<&Path>, index: usize) -> Self {
        let name = |dir: &Path, ext: &str| dir.join(format!("episode-{index:05}.{ext}"));
        Self {
            mcap: mcap_dir.map(|d| name(d, "mcap")),
            rrd: rrd_dir.map(|d| name(d, "rrd")),
            ..Self::none()
        }
    }

    /// Creates the folders of the log files and checks that the files can be written, so
    /// that a bad path is the caller's error before the episode runs.
    pub fn prepare(&self) -> Result<(), TaskError> {
        for path in [&self.mcap, &self.rrd].into_iter().flatten() {
            let cannot = |e: std::io::Error| {
                TaskError::Output(format!("cannot write {}: {e}", path.display()))
            };
            if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::create_dir_all(dir).map_err(cannot)?;
            }
            std::fs::File::create(path).map_err(cannot)?;
        }
        Ok(())
    }

    /// Whether nothing is logged.
    pub fn is_empty(&self) -> bool {
        self.mcap.is_none() && self.rrd.is_none() && !self.viewer
    }
}

/// A glass object's static description.
#[derive(Clone, Debug)]
pub struct LoggedObject {
    /// Instance name, also its frame.
    pub name: String,
    /// Category.
    pub category: Category,
    /// Mesh vertices in the object frame, m.
    pub vertices: Vec<[f32; 3]>,
    /// Mesh triangles.
    pub triangles: Vec<[u32; 3]>,
    /// Glass tint, linear RGB.
    pub tint: [f32; 3],
}

/// What does not move: the robot's link meshes, the objects' meshes, the table.
#[derive(Clone, Debug)]
pub struct StaticScene {
    /// Visual meshes of the robot's links, in their link frames.
    pub links: Vec<LinkMesh>,
    /// The glass objects.
    pub objects: Vec<LoggedObject>,
    /// The table, if any.
    pub table: Option<TableSpec>,
    /// The robot's joints in the order of every [`Snapshot::joints`].
    pub joints: Vec<String>,
}

/// The world at one instant.
#[derive(Clone, Debug)]
pub struct Snapshot {
    /// Simulated time, s.
    pub time_secs: f64,
    /// `world_from_frame` of every robot link with geometry and of every object.
    pub frames: Vec<(String, Isometry3<f64>)>,
    /// Joint names, positions (rad or m) and velocities.
    pub joints: Vec<(String, f64, f64)>,
    /// Distance between the two finger links, m.
    pub gripper_width_m: f64,
    /// Centres of the water spheres, m.
    pub water: Vec<Point3<f64>>,
    /// Their radius, m.
    pub water_radius_m: f64,
}

/// One head-camera frame.
#[derive(Clone, Debug)]
pub struct CameraShot {
    /// Simulated time, s.
    pub time_secs: f64,
    /// The rendered frame (intrinsics and `world_from_camera` included).
    pub frame: Frame,
    /// The raw sensor depth back-projected: points in the camera frame, m, and their colours.
    pub points: Vec<[f32; 3]>,
    /// Colours of `points`.
    pub colors: Vec<[u8; 3]>,
    /// TransNet stage 1's completed depth of the visible objects (ground-truth masks),
    /// back-projected: points in the camera frame, m.
    pub completed: Vec<[f32; 3]>,
    /// Colours of `completed`: the object's category colour.
    pub completed_colors: Vec<[u8; 3]>,
}

/// One object box: ground truth or an estimate.
#[derive(Clone, Debug)]
pub struct LoggedBox {
    /// Instance name.
    pub name: String,
    /// Category (colours the estimates).
    pub category: Category,
    /// Pose of the box centre in the world.
    pub world_from_box: Isometry3<f64>,
    /// Full extents, m.
    pub size_m: [f64; 3],
}

/// Severity of a task event.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EventLevel {
    /// Phase changes and outcomes.
    Info,
    /// Failures of the task.
    Warning,
    /// The episode stopped on an error or a panic.
    Error,
}

/// A log format.
pub trait Sink: Send + Sync {
    /// Logs what does not move, once, first.
    fn scene(&mut self, scene: &StaticScene) -> Result<(), String>;
    /// Logs a state sample.
    fn snapshot(&mut self, snapshot: &Snapshot) -> Result<(), String>;
    /// Logs a camera frame.
    fn camera(&mut self, shot: &CameraShot) -> Result<(), String>;
    /// Logs ground-truth and estimated boxes.
    fn boxes(
        &mut self,
        time_secs: f64,
        truth: &[LoggedBox],
        estimate: &[LoggedBox],
    ) -> Result<(), String>;
    /// Logs a task event.
    fn event(&mut self, time_secs: f64, level: EventLevel, text: &str) -> Result<(), String>;
    /// Completes the file; nothing is logged after.
    fn finish(&mut self) -> Result<(), String>;
}

/// Category colours of estimates, sRGB: bowl orange, water cup blue, wine cup magenta.
pub fn category_colour(category: Category) -> [u8; 3] {
    match category {
        Category::Bowl => [245, 145, 30],
        Category::WaterCup => [40, 140, 245],
        Category::WineCup => [220, 60, 200],
    }
}

/// Distance between the finger links in `frames` (`world_from_frame` by name), m; 0 when
/// either is missing.
pub fn gripper_width_m(frames: &[(String, Isometry3<f64>)]) -> f64 {
    let find = |link: &str| frames.iter().find(|(n, _)| n == link).map(|(_, p)| p);
    match FINGER_LINKS.map(find) {
        [Some(r), Some(l)] => (r.translation.vector - l.translation.vector).norm(),
        _ => 0.0,
    }
}

/// Samples an episode's world and feeds its sinks.
pub struct Recorder {
    sinks: Vec<Box<dyn Sink>>,
    /// Links with geometry, logged in every sample.
    links: Vec<String>,
    /// Joint names in configuration order.
    joints: Vec<String>,
    objects: Vec<String>,
    water: Vec<String>,
    water_radius_m: f64,
    next_sample_secs: f64,
    /// The first error a sink returned; logging stops there.
    error: Option<String>,
    finished: bool,
}

impl Recorder {
    /// Opens the files of `log` (`None` when it names none) and logs the scene of `world`.
    pub fn open(
        log: &EpisodeLog,
        title: &str,
        world: &mut SimWorld,
        model: &RobotModel,
    ) -> Result<Option<Self>, TaskError> {
        if log.is_empty() {
            return Ok(None);
        }
        let mut sinks: Vec<Box<dyn Sink>> = Vec::new();
        if let Some(path) = &log.mcap {
            sinks.push(Box::new(McapSink::create(path)?));
        }
        if let Some(path) = &log.rrd {
            sinks.push(Box::new(RrdSink::create(path, title)?));
        }
        if log.viewer {
            sinks.push(Box::new(RrdSink::spawn(title)?));
        }
        let links: Vec<LinkMesh> = world
            .spec()
            .robot
            .as_ref()
            .map(|(doc, _)| robot_visual_meshes(doc))
            .unwrap_or_default();
        let mut link_names: Vec<String> = links.iter().map(|l| l.link.clone()).collect();
        link_names.dedup();
        let objects: Vec<LoggedObject> = world
            .objects()
            .values()
            .map(|m| LoggedObject {
                name: m.spec.name.clone(),
                category: m.spec.category,
                vertices: m.mesh.vertices.clone(),
                triangles: m.mesh.triangles.clone(),
                tint: m.spec.tint.map(|c| c as f32),
            })
            .collect();
        let object_names = objects.iter().map(|o| o.name.clone()).collect();
        let joints: Vec<String> = (0..model.n_dof())
            .map(|dof| model.movable_joint(dof).name.clone())
            .collect();
        let scene = StaticScene {
            links,
            objects,
            table: world.spec().table.clone(),
            joints: joints.clone(),
        };
        let mut recorder = Self {
            sinks,
            links: link_names,
            joints,
            objects: object_names,
            water: Vec::new(),
            water_radius_m: 0.0,
            next_sample_secs: 0.0,
            error: None,
            finished: false,
        };
        recorder.each(|s| s.scene(&scene));
        recorder.each(|s| s.event(0.0, EventLevel::Info, title));
        recorder.sample(world);
        Ok(Some(recorder))
    }

    /// Runs `f` on every sink until one fails; keeps the first error.
    fn each(&mut self, mut f: impl FnMut(&mut dyn Sink) -> Result<(), String>) {
        if self.error.is_some() || self.finished {
            return;
        }
        for sink in &mut self.sinks {
            if let Err(e) = f(sink.as_mut()) {
                self.error = Some(e);
                return;
            }
        }
    }

    /// Tracks the water spheres `names` of radius `radius_m` from now on.
    pub fn add_water(&mut self, names: &[String], radius_m: f64, world: &mut SimWorld) {
        self.water = names.to_vec();
        self.water_radius_m = radius_m;
        let text = format!(
            "water: {} spheres of {:.1} mm",
            names.len(),
            radius_m * 1000.0
        );
        self.event(world, EventLevel::Info, &text);
        self.sample(world);
    }

    /// After a control tick: samples the world when a sample is due.
    pub fn tick(&mut self, world: &mut SimWorld) {
        if world.time_secs() + 1e-9 >= self.next_sample_secs {
            self.sample(world);
        }
    }

    /// Samples the world now.
    pub fn sample(&mut self, world: &mut SimWorld) {
        let time_secs = world.time_secs();
        self.next_sample_secs = time_secs + 1.0 / LOG_RATE_HZ;
        let snapshot = match self.snapshot(world) {
            Ok(s) => s,
            Err(e) => {
                self.error.get_or_insert(e);
                return;
            }
        };
        self.each(|s| s.snapshot(&snapshot));
    }

    fn snapshot(&self, world: &mut SimWorld) -> Result<Snapshot, String> {
        let time_secs = world.time_secs();
        let mut frames = Vec::with_capacity(self.links.len() + self.objects.len());
        for link in &self.links {
            let pose = world.link_pose(link).map_err(|e| e.to_string())?;
            frames.push((link.clone(), pose));
        }
        for name in &self.objects {
            frames.push((
                name.clone(),
                world.body_pose(name).map_err(|e| e.to_string())?,
            ));
        }
        let (q, v) = match (world.joint_positions(), world.joint_velocities()) {
            (Ok(q), Ok(v)) => (q, v),
            _ => (Default::default(), Default::default()),
        };
        let joints = self
            .joints
            .iter()
            .zip(q.iter().zip(v.iter()))
            .map(|(name, (q, v))| (name.clone(), *q, *v))
            .collect();
        let water = self
            .water
            .iter()
            .filter_map(|n| world.body_pose(n).ok())
            .map(|p| Point3::from(p.translation.vector))
            .collect();
        Ok(Snapshot {
            time_secs,
            gripper_width_m: gripper_width_m(&frames),
            frames,
            joints,
            water,
            water_radius_m: self.water_radius_m,
        })
    }

    /// Logs `frame`, the head camera's look at `time_secs` that perception was given.
    pub fn look(&mut self, frame: &Frame, time_secs: f64) {
        if self.error.is_some() || self.finished {
            return;
        }
        let shot = (|| -> Result<CameraShot, String> {
            let (points, colors) = back_project(frame);
            let (completed, completed_colors) = completed_points(frame, 0)?;
            Ok(CameraShot {
                time_secs,
                frame: frame.clone(),
                points,
                colors,
                completed,
                completed_colors,
            })
        })();
        match shot {
            Ok(shot) => self.each(|s| s.camera(&shot)),
            Err(e) => self.error = Some(e),
        }
    }

    /// Logs the ground truth of every object and `estimates` of some.
    pub fn boxes(&mut self, world: &SimWorld, estimates: &[LoggedBox]) {
        let truth: Vec<LoggedBox> = world
            .objects()
            .values()
            .filter_map(|m| {
                Some(LoggedBox {
                    name: m.spec.name.clone(),
                    category: m.spec.category,
                    world_from_box: world.body_pose(&m.spec.name).ok()?,
                    size_m: m.size(),
                })
            })
            .collect();
        let time_secs = world.time_secs();
        self.each(|s| s.boxes(time_secs, &truth, estimates));
    }

    /// Logs a task event at the world's time.
    pub fn event(&mut self, world: &SimWorld, level: EventLevel, text: &str) {
        let time_secs = world.time_secs();
        self.each(|s| s.event(time_secs, level, text));
    }

    /// Completes the files; the first error of any sink, if one failed.
    pub fn finish(mut self) -> Result<(), TaskError> {
        self.close()
    }

    fn close(&mut self) -> Result<(), TaskError> {
        if self.finished {
            return Ok(());
        }
        let mut error = self.error.take();
        for sink in &mut self.sinks {
            if let Err(e) = sink.finish() {
                error.get_or_insert(e);
            }
        }
        self.finished = true;
        match error {
            Some(e) => Err(TaskError::Output(format!("episode log: {e}"))),
            None => Ok(()),
        }
    }
}

impl Drop for Recorder {
    /// An episode that returns early or unwinds from a panic still leaves complete files.
    fn drop(&mut self) {
        if !self.finished {
            if std::thread::panicking() {
                self.each(|s| s.event(f64::NAN, EventLevel::Error, "the episode panicked"));
            }
            let _ = self.close();
        }
    }
}

/// Points and their colours.
type ColouredPoints = (Vec<[f32; 3]>, Vec<[u8; 3]>);

thread_local! {
    /// Stage 1 as shipped, loaded once per thread on first use.
    static STAGE1: std::cell::OnceCell<Result<Stage1, String>> = const { std::cell::OnceCell::new() };
}

/// Stage 1's completed depth of every object visible in `frame`, cut out by its ground-truth
/// mask, as camera-frame points coloured by category.
fn completed_points(frame: &Frame, seed: u64) -> Result<ColouredPoints, String> {
    let image = frame_to_image(frame, 0, seed);
    let device = compute_device();
    let mut patches = Vec::new();
    for object in frame.objects.iter().filter(|o| o.pixels >= 16) {
        let Ok(patch) = Patch::of_object(&image, object.info.id as u8, PATCH_SIZE) else {
            continue;
        };
        if let Ok(input) = Stage1Input::from_patch(&patch) {
            patches.push((patch, input, category_colour(object.info.category)));
        }
    }
    if patches.is_empty() {
        return Ok((Vec::new(), Vec::new()));
    }
    let estimates = STAGE1.with(|cell| {
        let stage1 = cell.get_or_init(|| {
            let dir = crate::default_stage1_weights();
            load_consistency(&dir, &device).map_err(|e| format!("stage 1 weights: {e}"))
        });
        let stage1 = stage1.as_ref().map_err(Clone::clone)?;
        let inputs: Vec<&Stage1Input> = patches.iter().map(|(_, i, _)| i).collect();
        stage1.estimate(&inputs, &device).map_err(|e| e.to_string())
    })?;
    let c = &frame.camera;
    let mut points = Vec::new();
    let mut colors = Vec::new();
    for ((patch, _, colour), estimate) in patches.iter().zip(&estimates) {
        let size = patch.size;
        for i in 0..size {
            for j in 0..size {
                let p = i * size + j;
                if patch.mask[p] < 0.5 {
                    continue;
                }
                let z = estimate.depth_m[p] as f64;
                let (u, v) = patch.patch_box.image_position(size, i, j);
                points.push(c.unproject([u, v], z).coords.cast::<f32>().into());
                colors.push(*colour);
            }
        }
    }
    Ok((points, colors))
}

/// The raw depth's valid pixels as points in the camera frame, with their RGB.
fn back_project(frame: &Frame) -> ColouredPoints {
    let c = &frame.camera;
    let w = c.width_px as usize;
    let mut points = Vec::new();
    let mut colors = Vec::new();
    for (k, &z) in frame.depth_raw.iter().enumerate() {
        if z <= 0.0 {
            continue;
        }
        let (u, v) = ((k % w) as f64 + 0.5, (k / w) as f64 + 0.5);
        points.push(c.unproject([u, v], z as f64).coords.cast::<f32>().into());
        colors.push(frame.rgb[k]);
    }
    (points, colors)
}
