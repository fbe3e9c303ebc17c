//! `clearbench view`: replays an episode's MCAP into Rerun, through the same Rerun sink that
//! logs a live episode.

use clearbench_robot::fetch::HEAD_CAMERA_FRAME;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use clearbench_sim::TableSpec;
use clearbench_sim::objects::Category;
use clearbench_sim::render::{CameraSpec, Frame, LinkMesh};
use foxglove::Decode;
use foxglove::messages::{
    CameraCalibration, FrameTransforms, JointStates, Log, PointCloud, Pose, RawImage, SceneEntity,
    SceneUpdate,
};
use nalgebra::{Isometry3, Point3, Quaternion, Translation3, UnitQuaternion};

use crate::TaskError;
use crate::record::{
    CATEGORY_KEY, CameraShot, EventLevel, LoggedBox, LoggedObject, RrdSink, Sink, Snapshot,
    StaticScene, gripper_width_m,
};

/// Where a replay goes.
#[derive(Clone, Debug, PartialEq)]
pub enum ViewTarget {
    /// A viewer spawned from `rerun` on PATH.
    Spawn,
    /// A `.rrd` file.
    File(PathBuf),
}

/// What a replay read.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ReplaySummary {
    /// Messages replayed.
    pub messages: usize,
    /// Camera frames among them.
    pub camera_frames: usize,
    /// Simulated time of the last message, s.
    pub end_secs: f64,
    /// Why the file ended early, when it did (only with `partial`).
    pub truncated: Option<String>,
}

/// The `rerun` viewer on PATH, if there is one.
pub fn rerun_on_path() -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|dir| dir.join("rerun"))
        .find(|candidate| candidate.is_file())
}

/// The MCAP magic that opens and closes every file.
const MAGIC: &[u8] = b"\x89MCAP0\r\n";

/// A message read back: topic, simulated time (ns) and payload.
struct Record {
    topic: String,
    nanos: u64,
    data: Vec<u8>,
}

/// The messages of the MCAP at `path`, in file order, and why it ended early if it did.
fn read_records(path: &Path) -> Result<(Vec<Record>, Option<String>), TaskError> {
    let shown = path.display();
    let bytes =
        std::fs::read(path).map_err(|e| TaskError::Input(format!("cannot read {shown}: {e}")))?;
    if !bytes.starts_with(MAGIC) {
        return Err(TaskError::Input(format!(
            "{shown}: not an MCAP file (it does not start with the MCAP magic)"
        )));
    }
    let options = enumset::EnumSet::only(mcap::read::Options::IgnoreEndMagic);
    let stream = mcap::MessageStream::new_with_options(&bytes, options)
        .map_err(|e| TaskError::Input(format!("{shown}: unreadable MCAP: {e}")))?;
    let mut records = Vec::new();
    let mut cut = None;
    for message in stream {
        match message {
            Ok(m) => records.push(Record {
                topic: m.channel.topic.clone(),
                nanos: m.log_time,
                data: m.data.into_owned(),
            }),
            Err(e) => {
                cut = Some(format!("{e}"));
                break;
            }
        }
    }
    if cut.is_none() && !bytes.ends_with(MAGIC) {
        cut = Some("the file has no footer".into());
    }
    Ok((records, cut))
}

fn decode<T: Decode>(record: &Record) -> Result<T, String> {
    T::decode(record.data.as_slice())
        .map_err(|e| format!("a {} message does not decode: {e}", record.topic))
}

fn isometry(pose: &Option<Pose>) -> Isometry3<f64> {
    let Some(pose) = pose else {
        return Isometry3::identity();
    };
    let t = pose.position.unwrap_or_default();
    let q = pose.orientation.unwrap_or_default();
    Isometry3::from_parts(
        Translation3::new(t.x, t.y, t.z),
        UnitQuaternion::from_quaternion(Quaternion::new(q.w, q.x, q.y, q.z)),
    )
}

fn category_of(entity: &SceneEntity) -> Option<Category> {
    entity
        .metadata
        .iter()
        .find(|kv| kv.key == CATEGORY_KEY)
        .and_then(|kv| Category::from_name(&kv.value))
}

fn mesh_of(entity: &SceneEntity) -> (Vec<[f32; 3]>, Vec<[u32; 3]>, [f32; 3]) {
    let mut vertices = Vec::new();
    let mut triangles = Vec::new();
    let mut colour = [0.6, 0.6, 0.6];
    for list in &entity.triangles {
        let base = vertices.len() as u32;
        vertices.extend(
            list.points
                .iter()
                .map(|p| [p.x as f32, p.y as f32, p.z as f32]),
        );
        triangles.extend(
            list.indices
                .chunks_exact(3)
                .map(|t| [t[0] + base, t[1] + base, t[2] + base]),
        );
        if let Some(c) = &list.color {
            colour = [c.r as f32, c.g as f32, c.b as f32];
        }
    }
    (vertices, triangles, colour)
}

/// The static scene of the episode's first `/scene` message.
fn static_scene(update: &SceneUpdate) -> StaticScene {
    let mut links = Vec::new();
    let mut objects = Vec::new();
    let mut table = None;
    for entity in &update.entities {
        if entity.id.starts_with("robot/") {
            let (vertices, triangles, albedo) = mesh_of(entity);
            links.push(LinkMesh {
                link: entity.frame_id.clone(),
                vertices,
                triangles,
                albedo,
            });
        } else if let Some(name) = entity.id.strip_prefix("objects/") {
            let (vertices, triangles, tint) = mesh_of(entity);
            objects.push(LoggedObject {
                name: name.to_owned(),
                category: category_of(entity).unwrap_or(Category::WaterCup),
                vertices,
                triangles,
                tint,
            });
        } else if entity.id == "table"
            && let Some(cube) = entity.cubes.first()
        {
            let size = cube.size.unwrap_or_default();
            let centre = isometry(&cube.pose).translation.vector;
            table = Some(TableSpec {
                size_m: [size.x, size.y, size.z],
                centre_xy_m: [centre.x, centre.y],
                ..TableSpec::default()
            });
        }
    }
    StaticScene {
        links,
        objects,
        table,
        joints: Vec::new(),
    }
}

/// The boxes of a `/objects/...` update.
fn boxes_of(update: &SceneUpdate) -> Vec<LoggedBox> {
    update
        .entities
        .iter()
        .filter_map(|entity| {
            let cube = entity.cubes.first()?;
            let size = cube.size.unwrap_or_default();
            Some(LoggedBox {
                name: entity
                    .id
                    .split_once('/')
                    .map_or(entity.id.as_str(), |(_, n)| n)
                    .to_owned(),
                category: category_of(entity)?,
                world_from_box: isometry(&cube.pose),
                size_m: [size.x, size.y, size.z],
            })
        })
        .collect()
}

/// Replays the MCAP at `path` into `target`. A truncated file is an error unless `partial`.
pub fn replay_mcap(
    path: &Path,
    target: &ViewTarget,
    partial: bool,
) -> Result<ReplaySummary, TaskError> {
    let shown = path.display().to_string();
    let (records, cut) = read_records(path)?;
    if let Some(cut) = &cut
        && !partial
    {
        return Err(TaskError::Input(format!(
            "{shown}: truncated after {} messages ({cut}); the episode did not finish. \
             `--partial` replays what it holds",
            records.len()
        )));
    }
    let bad = |e: String| TaskError::Input(format!("{shown}: {e}"));
    let first_scene = records
        .iter()
        .position(|r| r.topic == "/scene")
        .ok_or_else(|| bad("no /scene message: not a clearbench episode log".into()))?;
    let title = records
        .iter()
        .find(|r| r.topic == "/events")
        .and_then(|r| decode::<Log>(r).ok())
        .map_or_else(|| shown.clone(), |log| log.message);
    let mut scene = static_scene(&decode::<SceneUpdate>(&records[first_scene]).map_err(bad)?);
    if let Some(first) = records.iter().find(|r| r.topic == "/joint_states") {
        let joints: JointStates = decode(first).map_err(bad)?;
        scene.joints = joints.joints.into_iter().map(|j| j.name).collect();
    }
    let sink = match target {
        ViewTarget::Spawn => RrdSink::spawn(&title)?,
        ViewTarget::File(out) => RrdSink::create(out, &title)?,
    };
    let mut replay = Replay::new(shown.clone(), sink, cut);
    replay.sink.scene(&scene).map_err(bad)?;
    for (k, record) in records.iter().enumerate() {
        replay.message(record, k == first_scene)?;
    }
    replay.flush()?;
    replay.sink.finish().map_err(bad)?;
    Ok(replay.summary)
}

/// The state of a replay between messages: the sample being assembled, the latest camera
/// images and boxes.
struct Replay {
    /// The log's path, for errors.
    shown: String,
    sink: RrdSink,
    summary: ReplaySummary,
    /// The robot's sample of the latest `/tf`, written when the next sample begins.
    pending: Option<Snapshot>,
    calibration: Option<CameraCalibration>,
    depth: Option<RawImage>,
    rgb: Option<RawImage>,
    completed: Option<PointCloud>,
    world_from_camera: Isometry3<f64>,
    water_radius_m: f64,
    estimates: BTreeMap<String, LoggedBox>,
    truths: Vec<LoggedBox>,
}

impl Replay {
    fn new(shown: String, sink: RrdSink, truncated: Option<String>) -> Self {
        Self {
            shown,
            sink,
            summary: ReplaySummary {
                truncated,
                ..ReplaySummary::default()
            },
            pending: None,
            calibration: None,
            depth: None,
            rgb: None,
            completed: None,
            world_from_camera: Isometry3::identity(),
            water_radius_m: 0.0,
            estimates: BTreeMap::new(),
            truths: Vec::new(),
        }
    }

    /// The error of a message that does not decode or does not fit.
    fn bad(&self, e: String) -> TaskError {
        TaskError::Input(format!("{}: {e}", self.shown))
    }

    /// Decodes `record` as a `T`.
    fn decode<T: Decode>(&self, record: &Record) -> Result<T, TaskError> {
        decode(record).map_err(|e| self.bad(e))
    }

    /// Writes the pending robot sample, if any.
    fn flush(&mut self) -> Result<(), TaskError> {
        if let Some(s) = self.pending.take() {
            self.sink.snapshot(&s).map_err(|e| self.bad(e))?;
        }
        Ok(())
    }

    /// Replays one message; `first_scene` marks the static scene, replayed before.
    fn message(&mut self, record: &Record, first_scene: bool) -> Result<(), TaskError> {
        let t = record.nanos as f64 * 1e-9;
        self.summary.messages += 1;
        self.summary.end_secs = self.summary.end_secs.max(t);
        match record.topic.as_str() {
            "/tf" => self.transforms(t, record)?,
            "/joint_states" => {
                let joints: JointStates = self.decode(record)?;
                if let Some(s) = &mut self.pending {
                    s.joints = joints
                        .joints
                        .iter()
                        .map(|j| {
                            (
                                j.name.clone(),
                                j.position.unwrap_or(0.0),
                                j.velocity.unwrap_or(0.0),
                            )
                        })
                        .collect();
                }
            }
            // The first is the static scene, replayed before; later ones carry the water.
            "/scene" if !first_scene => self.water(record)?,
            "/camera/calibration" => self.calibration = Some(self.decode(record)?),
            "/camera/rgb" => self.rgb = Some(self.decode(record)?),
            "/camera/depth" => self.depth = Some(self.decode(record)?),
            "/camera/completed_points" => self.completed = Some(self.decode(record)?),
            "/camera/points" => self.camera(t, record)?,
            "/objects/truth" => {
                self.flush()?;
                self.truths = boxes_of(&self.decode(record)?);
            }
            "/objects/estimate" => {
                for b in boxes_of(&self.decode(record)?) {
                    self.estimates.insert(b.name.clone(), b);
                }
                let estimate: Vec<LoggedBox> = self.estimates.values().cloned().collect();
                let written = self.sink.boxes(t, &self.truths, &estimate);
                written.map_err(|e| self.bad(e))?;
            }
            "/events" => {
                self.flush()?;
                let log: Log = self.decode(record)?;
                let level = match log.level {
                    3 => EventLevel::Warning,
                    4 | 5 => EventLevel::Error,
                    _ => EventLevel::Info,
                };
                let written = self.sink.event(t, level, &log.message);
                written.map_err(|e| self.bad(e))?;
            }
            _ => {}
        }
        Ok(())
    }

    /// A `/tf` message: the camera's pose, or the robot's links, which begin a sample.
    fn transforms(&mut self, t: f64, record: &Record) -> Result<(), TaskError> {
        let tf: FrameTransforms = self.decode(record)?;
        let frames: Vec<(String, Isometry3<f64>)> = tf
            .transforms
            .iter()
            .map(|f| {
                let p = Pose {
                    position: f.translation,
                    orientation: f.rotation,
                };
                (f.child_frame_id.clone(), isometry(&Some(p)))
            })
            .collect();
        if let [(name, pose)] = frames.as_slice()
            && name == HEAD_CAMERA_FRAME
        {
            self.world_from_camera = *pose;
            return Ok(());
        }
        self.flush()?;
        self.pending = Some(Snapshot {
            time_secs: t,
            gripper_width_m: gripper_width_m(&frames),
            frames,
            joints: Vec::new(),
            water: Vec::new(),
            water_radius_m: self.water_radius_m,
        });
        Ok(())
    }

    /// A later `/scene` message: the water's spheres, into the pending sample.
    fn water(&mut self, record: &Record) -> Result<(), TaskError> {
        let update: SceneUpdate = self.decode(record)?;
        for entity in update.entities.iter().filter(|e| e.id == "water") {
            let water: Vec<Point3<f64>> = entity
                .spheres
                .iter()
                .map(|s| Point3::from(isometry(&s.pose).translation.vector))
                .collect();
            if let Some(first) = entity.spheres.first() {
                self.water_radius_m = first.size.unwrap_or_default().x / 2.0;
            }
            if let Some(s) = &mut self.pending {
                s.water = water;
                s.water_radius_m = self.water_radius_m;
            }
        }
        Ok(())
    }

    /// A `/camera/points` message, which closes a camera frame: the shot from the images
    /// logged before it.
    fn camera(&mut self, t: f64, record: &Record) -> Result<(), TaskError> {
        self.flush()?;
        let cloud: PointCloud = self.decode(record)?;
        let (Some(c), Some(rgb), Some(depth)) =
            (&self.calibration, self.rgb.take(), self.depth.take())
        else {
            return Err(self.bad("a point cloud without its camera images".into()));
        };
        let completed = self.completed.take().unwrap_or_default();
        let shot = camera_shot(
            t,
            c,
            &rgb,
            &depth,
            &cloud,
            &completed,
            self.world_from_camera,
        )
        .map_err(|e| self.bad(e))?;
        let written = self.sink.camera(&shot);
        written.map_err(|e| self.bad(e))?;
        self.summary.camera_frames += 1;
        Ok(())
    }
}

/// A camera frame rebuilt from its logged images.
fn camera_shot(
    time_secs: f64,
    calibration: &CameraCalibration,
    rgb: &RawImage,
    depth: &RawImage,
    cloud: &PointCloud,
    completed: &PointCloud,
    world_from_camera: Isometry3<f64>,
) -> Result<CameraShot, String> {
    let (w, h) = (calibration.width, calibration.height);
    let n = (w * h) as usize;
    if calibration.k.len() != 9 || rgb.data.len() != 3 * n || depth.data.len() != 4 * n {
        return Err(format!(
            "camera images do not match their {w}×{h} calibration"
        ));
    }
    let k = &calibration.k;
    let camera = CameraSpec {
        width_px: w,
        height_px: h,
        fx: k[0],
        fy: k[4],
        cx: k[2],
        cy: k[5],
    };
    let depth_raw: Vec<f32> = depth
        .data
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    let (points, colors) = cloud_points(cloud);
    let (completed, completed_colors) = cloud_points(completed);
    Ok(CameraShot {
        time_secs,
        frame: Frame {
            rgb: rgb
                .data
                .chunks_exact(3)
                .map(|c| [c[0], c[1], c[2]])
                .collect(),
            depth_raw,
            ..Frame::empty(camera, world_from_camera)
        },
        points,
        colors,
        completed,
        completed_colors,
    })
}

/// The points and colours of a cloud in the layout the MCAP sink writes (16-byte points).
fn cloud_points(cloud: &PointCloud) -> (Vec<[f32; 3]>, Vec<[u8; 3]>) {
    let stride = (cloud.point_stride as usize).max(16);
    let mut points = Vec::new();
    let mut colors = Vec::new();
    for p in cloud.data.chunks_exact(stride) {
        let f = |o: usize| f32::from_le_bytes([p[o], p[o + 1], p[o + 2], p[o + 3]]);
        points.push([f(0), f(4), f(8)]);
        colors.push([p[12], p[13], p[14]]);
    }
    (points, colors)
}
