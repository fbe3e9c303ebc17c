//! The Rerun sink: one `.rrd` recording per episode on the `sim_time` timeline.
//!
//! Entities:
//! - `world/robot/LINK`: the link's transform over time and its visual mesh;
//! - `world/objects/NAME`: each glass object's transform and translucent mesh;
//! - `world/table`, `world/water` (the pouring water as points);
//! - `world/camera`: the head camera's pose; `world/camera/image` its `Pinhole` with `rgb` and
//!   `depth` (raw sensor depth, m); `world/camera/points` the sensor's point cloud and
//!   `world/camera/completed_points` TransNet stage 1's completed depth of the objects;
//! - `world/boxes/truth` (white) and `world/boxes/estimate` (coloured by category);
//! - `joints` (one series per joint, rad or m) and `gripper/width_m` as time series;
//!   `events` as a text log.

use std::collections::BTreeMap;
use std::path::Path;

use nalgebra::Isometry3;
use rerun::{
    Boxes3D, Color, DepthImage, Image, Mesh3D, Pinhole, Points3D, Quaternion, RecordingStream,
    Scalars, SeriesLines, TextLog, TimeColumn, Transform3D, ViewCoordinates,
};

use super::{CameraShot, EventLevel, LoggedBox, Sink, Snapshot, StaticScene, category_colour};
use crate::TaskError;

/// The timeline of every entity.
pub const TIMELINE: &str = "sim_time";

/// State samples sent to Rerun together, as columns: one `log` call per entity and sample
/// would cost more than the episode's physics.
const SAMPLES_PER_BATCH: usize = 60;

/// State samples not sent yet.
#[derive(Default)]
struct Series {
    times: Vec<f64>,
    /// Per entity path: translations and rotations.
    transforms: BTreeMap<String, (Vec<[f32; 3]>, Vec<Quaternion>)>,
    /// The joint positions of every sample, one after the other.
    joints: Vec<f64>,
    /// The gripper's opening per sample, m.
    gripper_width_m: Vec<f64>,
}

/// One link's merged visual meshes: vertices, triangles, vertex colours.
type LinkGeometry = (Vec<[f32; 3]>, Vec<[u32; 3]>, Vec<Color>);

/// Writes one episode's Rerun recording.
pub struct RrdSink {
    stream: Option<RecordingStream>,
    /// Entity path of each logged frame name.
    paths: BTreeMap<String, String>,
    series: Series,
    path: String,
}

fn rerun_error(path: &str, e: impl std::fmt::Display) -> String {
    format!("cannot write {path}: {e}")
}

fn transform(p: &Isometry3<f64>) -> Transform3D {
    let (t, q) = (p.translation.vector, p.rotation.coords);
    Transform3D::from_translation_rotation(
        [t.x as f32, t.y as f32, t.z as f32],
        Quaternion::from_xyzw([q.x as f32, q.y as f32, q.z as f32, q.w as f32]),
    )
}

fn rgba([r, g, b]: [f32; 3], a: f32) -> Color {
    let c = |x: f32| (x.clamp(0.0, 1.0) * 255.0).round() as u8;
    Color::from_unmultiplied_rgba(c(r), c(g), c(b), c(a))
}

/// Coloured points of radius `radius_m`.
fn points(points: &[[f32; 3]], colors: &[[u8; 3]], radius_m: f32) -> Points3D {
    Points3D::new(points.iter().copied())
        .with_colors(colors.iter().map(|c| Color::from_rgb(c[0], c[1], c[2])))
        .with_radii([radius_m])
}

fn boxes(items: &[LoggedBox], colour: impl Fn(&LoggedBox) -> Color) -> Boxes3D {
    Boxes3D::from_centers_and_sizes(
        items.iter().map(|b| {
            let t = b.world_from_box.translation.vector;
            [t.x as f32, t.y as f32, t.z as f32]
        }),
        items.iter().map(|b| b.size_m.map(|s| s as f32)),
    )
    .with_quaternions(items.iter().map(|b| {
        let q = b.world_from_box.rotation.coords;
        Quaternion::from_xyzw([q.x as f32, q.y as f32, q.z as f32, q.w as f32])
    }))
    .with_colors(items.iter().map(colour))
    .with_labels(items.iter().map(|b| b.name.clone()))
}

impl RrdSink {
    /// Starts the recording `title`, saved to `path`.
    pub fn create(path: &Path, title: &str) -> Result<Self, TaskError> {
        let shown = path.display().to_string();
        // Fail early and clearly when the file cannot be created.
        std::fs::File::create(path)
            .map_err(|e| TaskError::Output(format!("cannot write {shown}: {e}")))?;
        let stream = rerun::RecordingStreamBuilder::new("clearbench")
            .recording_name(title)
            .send_properties(false)
            .save(path)
            .map_err(|e| TaskError::Output(rerun_error(&shown, e)))?;
        Ok(Self {
            stream: Some(stream),
            paths: BTreeMap::new(),
            series: Series::default(),
            path: shown,
        })
    }

    /// Starts the recording `title`, streamed to a Rerun viewer spawned from PATH.
    pub fn spawn(title: &str) -> Result<Self, TaskError> {
        let stream = rerun::RecordingStreamBuilder::new("clearbench")
            .recording_name(title)
            .send_properties(false)
            .spawn()
            .map_err(|e| TaskError::Output(format!("cannot spawn the Rerun viewer: {e}")))?;
        Ok(Self {
            stream: Some(stream),
            paths: BTreeMap::new(),
            series: Series::default(),
            path: "the Rerun viewer".into(),
        })
    }

    fn stream(&self) -> Result<&RecordingStream, String> {
        self.stream
            .as_ref()
            .ok_or_else(|| format!("{}: already finished", self.path))
    }

    /// Sends the buffered state samples as columns.
    fn send_series(&mut self) -> Result<(), String> {
        let series = std::mem::take(&mut self.series);
        if series.times.is_empty() {
            return Ok(());
        }
        let stream = self.stream()?;
        let e = |e: &dyn std::fmt::Display| rerun_error(&self.path, e);
        let times = || {
            [TimeColumn::new_duration_secs(
                TIMELINE,
                series.times.iter().copied(),
            )]
        };
        for (entity, (translations, rotations)) in series.transforms {
            let columns = Transform3D::update_fields()
                .with_many_translation(translations)
                .with_many_quaternion(rotations)
                .columns_of_unit_batches()
                .map_err(|x| e(&x))?;
            stream
                .send_columns(entity, times(), columns)
                .map_err(|x| e(&x))?;
        }
        let per_sample = series.joints.len() / series.times.len();
        if per_sample > 0 {
            let columns = Scalars::new(series.joints)
                .columns(std::iter::repeat_n(per_sample, series.times.len()))
                .map_err(|x| e(&x))?;
            stream
                .send_columns("joints", times(), columns)
                .map_err(|x| e(&x))?;
        }
        let columns = Scalars::new(series.gripper_width_m)
            .columns_of_unit_batches()
            .map_err(|x| e(&x))?;
        stream
            .send_columns("gripper/width_m", times(), columns)
            .map_err(|x| e(&x))?;
        Ok(())
    }

    fn at(&self, time_secs: f64) -> Result<&RecordingStream, String> {
        let stream = self.stream()?;
        if time_secs.is_finite() {
            stream.set_duration_secs(TIMELINE, time_secs);
        }
        Ok(stream)
    }
}

impl Sink for RrdSink {
    fn scene(&mut self, scene: &StaticScene) -> Result<(), String> {
        let path = self.path.clone();
        let e = |e: rerun::RecordingStreamError| rerun_error(&path, e);
        let mut meshes: BTreeMap<&str, LinkGeometry> = BTreeMap::new();
        for link in &scene.links {
            let (vertices, triangles, colours) = meshes.entry(&link.link).or_default();
            let base = vertices.len() as u32;
            vertices.extend_from_slice(&link.vertices);
            triangles.extend(link.triangles.iter().map(|t| t.map(|i| i + base)));
            colours.extend(std::iter::repeat_n(
                rgba(link.albedo, 1.0),
                link.vertices.len(),
            ));
        }
        let stream = self.stream()?;
        stream
            .log_static("world", &ViewCoordinates::RIGHT_HAND_Z_UP())
            .map_err(e)?;
        let mut paths = BTreeMap::new();
        for (link, (vertices, triangles, colours)) in meshes {
            let entity = format!("world/robot/{link}");
            stream
                .log_static(
                    entity.as_str(),
                    &Mesh3D::new(vertices)
                        .with_triangle_indices(triangles)
                        .with_vertex_colors(colours),
                )
                .map_err(e)?;
            paths.insert(link.to_owned(), entity);
        }
        for object in &scene.objects {
            let entity = format!("world/objects/{}", object.name);
            stream
                .log_static(
                    entity.as_str(),
                    &Mesh3D::new(object.vertices.iter().copied())
                        .with_triangle_indices(object.triangles.iter().copied())
                        .with_albedo_factor(rgba(object.tint, 0.35).0),
                )
                .map_err(e)?;
            paths.insert(object.name.clone(), entity);
        }
        if let Some(table) = &scene.table {
            let [sx, sy, sz] = table.size_m.map(|s| s as f32);
            let [cx, cy] = table.centre_xy_m.map(|s| s as f32);
            stream
                .log_static(
                    "world/table",
                    &Boxes3D::from_centers_and_sizes([[cx, cy, sz / 2.0]], [[sx, sy, sz]])
                        .with_colors([rgba([0.55, 0.42, 0.3], 1.0)])
                        .with_fill_mode(rerun::FillMode::Solid),
                )
                .map_err(e)?;
        }
        stream
            .log_static(
                "joints",
                &SeriesLines::new().with_names(scene.joints.iter().cloned()),
            )
            .map_err(e)?;
        self.paths = paths;
        Ok(())
    }

    fn snapshot(&mut self, s: &Snapshot) -> Result<(), String> {
        let series = &mut self.series;
        series.times.push(s.time_secs);
        for (name, pose) in &s.frames {
            if let Some(entity) = self.paths.get(name) {
                let (t, q) = (pose.translation.vector, pose.rotation.coords);
                let (translations, rotations) =
                    series.transforms.entry(entity.clone()).or_default();
                translations.push([t.x as f32, t.y as f32, t.z as f32]);
                rotations.push(Quaternion::from_xyzw([
                    q.x as f32, q.y as f32, q.z as f32, q.w as f32,
                ]));
            }
        }
        series.joints.extend(s.joints.iter().map(|(_, q, _)| *q));
        series.gripper_width_m.push(s.gripper_width_m);
        if series.times.len() >= SAMPLES_PER_BATCH {
            self.send_series()?;
        }
        let path = self.path.clone();
        let e = |e: rerun::RecordingStreamError| rerun_error(&path, e);
        let stream = self.at(s.time_secs)?;
        if !s.water.is_empty() {
            stream
                .log(
                    "world/water",
                    &Points3D::new(s.water.iter().map(|p| [p.x as f32, p.y as f32, p.z as f32]))
                        .with_radii([s.water_radius_m as f32])
                        .with_colors([rgba([0.2, 0.45, 0.95], 0.9)]),
                )
                .map_err(e)?;
        }
        Ok(())
    }

    fn camera(&mut self, shot: &CameraShot) -> Result<(), String> {
        let path = self.path.clone();
        let e = |e: rerun::RecordingStreamError| rerun_error(&path, e);
        let stream = self.at(shot.time_secs)?;
        let frame = &shot.frame;
        let c = &frame.camera;
        let (w, h) = (c.width_px, c.height_px);
        stream
            .log("world/camera", &transform(&frame.world_from_camera))
            .map_err(e)?;
        stream
            .log(
                "world/camera/image",
                &Pinhole::from_focal_length_and_resolution(
                    [c.fx as f32, c.fy as f32],
                    [w as f32, h as f32],
                )
                .with_principal_point([c.cx as f32, c.cy as f32])
                .with_image_plane_distance(0.2),
            )
            .map_err(e)?;
        let rgb: Vec<u8> = frame.rgb.iter().flatten().copied().collect();
        stream
            .log("world/camera/image/rgb", &Image::from_rgb24(rgb, [w, h]))
            .map_err(e)?;
        let depth: Vec<u8> = frame
            .depth_raw
            .iter()
            .flat_map(|d| d.to_le_bytes())
            .collect();
        stream
            .log(
                "world/camera/image/depth",
                &DepthImage::from_data_type_and_bytes(depth, [w, h], rerun::ChannelDatatype::F32)
                    .with_meter(1.0),
            )
            .map_err(e)?;
        stream
            .log(
                "world/camera/points",
                &points(&shot.points, &shot.colors, 0.002),
            )
            .map_err(e)?;
        stream
            .log(
                "world/camera/completed_points",
                &points(&shot.completed, &shot.completed_colors, 0.0025),
            )
            .map_err(e)
    }

    fn boxes(
        &mut self,
        time_secs: f64,
        truth: &[LoggedBox],
        estimate: &[LoggedBox],
    ) -> Result<(), String> {
        let path = self.path.clone();
        let e = |e: rerun::RecordingStreamError| rerun_error(&path, e);
        let stream = self.at(time_secs)?;
        stream
            .log(
                "world/boxes/truth",
                &boxes(truth, |_| Color::from_rgb(255, 255, 255)),
            )
            .map_err(e)?;
        stream
            .log(
                "world/boxes/estimate",
                &boxes(estimate, |b| {
                    let [r, g, bl] = category_colour(b.category);
                    Color::from_rgb(r, g, bl)
                }),
            )
            .map_err(e)
    }

    fn event(&mut self, time_secs: f64, level: EventLevel, text: &str) -> Result<(), String> {
        let path = self.path.clone();
        let stream = self.at(time_secs)?;
        let level = match level {
            EventLevel::Info => rerun::TextLogLevel::INFO,
            EventLevel::Warning => rerun::TextLogLevel::WARN,
            EventLevel::Error => rerun::TextLogLevel::ERROR,
        };
        stream
            .log("events", &TextLog::new(text).with_level(level))
            .map_err(|e| rerun_error(&path, e))
    }

    fn finish(&mut self) -> Result<(), String> {
        if self.stream.is_none() {
            return Ok(());
        }
        self.send_series()?;
        let Some(stream) = self.stream.take() else {
            return Ok(());
        };
        stream
            .flush_blocking()
            .map_err(|e| format!("cannot finish {}: {e}", self.path))
    }
}
