//! The MCAP sink: Foxglove's well-known schemas in protobuf, zstd-compressed chunks.

use clearbench_robot::fetch::HEAD_CAMERA_FRAME;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use clearbench_sim::objects::Category;
use foxglove::Encode;
use foxglove::messages::{
    CameraCalibration, Color, CubePrimitive, FrameTransform, FrameTransforms, JointState,
    JointStates, KeyValuePair, Log, PackedElementField, PointCloud, Pose, Quaternion, RawImage,
    SceneEntity, SceneUpdate, SpherePrimitive, Timestamp, TriangleListPrimitive, Vector3, log,
    packed_element_field,
};
use nalgebra::Isometry3;

use super::{CameraShot, EventLevel, LoggedBox, Sink, Snapshot, StaticScene, category_colour};
use crate::TaskError;

/// The world frame of every transform.
pub const WORLD_FRAME: &str = "world";

/// Topics of an episode's MCAP and their schemas.
pub const MCAP_TOPICS: [(&str, &str); 11] = [
    ("/camera/rgb", "foxglove.RawImage"),
    ("/camera/depth", "foxglove.RawImage"),
    ("/camera/calibration", "foxglove.CameraCalibration"),
    ("/camera/points", "foxglove.PointCloud"),
    ("/camera/completed_points", "foxglove.PointCloud"),
    ("/tf", "foxglove.FrameTransforms"),
    ("/joint_states", "foxglove.JointStates"),
    ("/scene", "foxglove.SceneUpdate"),
    ("/objects/truth", "foxglove.SceneUpdate"),
    ("/objects/estimate", "foxglove.SceneUpdate"),
    ("/events", "foxglove.Log"),
];

/// Uncompressed size at which a chunk is closed and written, bytes: about one camera frame.
const CHUNK_SIZE: u64 = 512 * 1024;

/// Writes one episode's MCAP.
pub struct McapSink {
    writer: Option<mcap::Writer<BufWriter<File>>>,
    /// Channel ids in [`MCAP_TOPICS`] order.
    channels: Vec<u16>,
    sequence: u32,
    /// Latest simulated time, ns (stamps events without a time of their own).
    last_nanos: u64,
    path: String,
}

fn nanos(time_secs: f64) -> u64 {
    (time_secs.max(0.0) * 1e9).round() as u64
}

fn stamp(nanos: u64) -> Timestamp {
    Timestamp::new(
        (nanos / 1_000_000_000) as u32,
        (nanos % 1_000_000_000) as u32,
    )
}

fn pose(p: &Isometry3<f64>) -> Pose {
    let (t, q) = (p.translation.vector, p.rotation.coords);
    Pose {
        position: Some(Vector3 {
            x: t.x,
            y: t.y,
            z: t.z,
        }),
        orientation: Some(Quaternion {
            x: q.x,
            y: q.y,
            z: q.z,
            w: q.w,
        }),
    }
}

fn colour([r, g, b]: [f32; 3], a: f64) -> Color {
    Color {
        r: r as f64,
        g: g as f64,
        b: b as f64,
        a,
    }
}

impl McapSink {
    /// Creates `path` with its schemas and channels.
    pub fn create(path: &Path) -> Result<Self, TaskError> {
        let shown = path.display().to_string();
        let cannot =
            |e: &dyn std::fmt::Display| TaskError::Output(format!("cannot write {shown}: {e}"));
        let file = File::create(path).map_err(|e| cannot(&e))?;
        let options = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(CHUNK_SIZE))
            .profile("")
            .library(concat!("clearbench ", env!("CARGO_PKG_VERSION")));
        let mut writer = options
            .create(BufWriter::new(file))
            .map_err(|e| cannot(&e))?;
        let mut channels = Vec::new();
        for (topic, schema) in MCAP_TOPICS {
            let (name, encoding, data) = schema_of(schema).ok_or_else(|| {
                TaskError::Output(format!("the foxglove crate lacks the schema {schema}"))
            })?;
            let schema_id = writer
                .add_schema(&name, &encoding, &data)
                .map_err(|e| cannot(&e))?;
            let id = writer
                .add_channel(schema_id, topic, "protobuf", &BTreeMap::new())
                .map_err(|e| cannot(&e))?;
            channels.push(id);
        }
        Ok(Self {
            writer: Some(writer),
            channels,
            sequence: 0,
            last_nanos: 0,
            path: shown,
        })
    }

    fn write(&mut self, topic: usize, nanos: u64, message: &impl Encode) -> Result<(), String> {
        let mut data = Vec::new();
        message
            .encode(&mut data)
            .map_err(|e| format!("{}: cannot encode {}: {e}", self.path, MCAP_TOPICS[topic].0))?;
        let Some(writer) = self.writer.as_mut() else {
            return Err(format!("{}: already finished", self.path));
        };
        self.sequence += 1;
        self.last_nanos = self.last_nanos.max(nanos);
        writer
            .write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: self.channels[topic],
                    sequence: self.sequence,
                    log_time: nanos,
                    publish_time: nanos,
                },
                &data,
            )
            .map_err(|e| format!("cannot write {}: {e}", self.path))
    }
}

/// Name, encoding and data of the Foxglove schema `name`.
fn schema_of(name: &str) -> Option<(String, String, Vec<u8>)> {
    let schema = match name {
        "foxglove.RawImage" => RawImage::get_schema(),
        "foxglove.CameraCalibration" => CameraCalibration::get_schema(),
        "foxglove.PointCloud" => PointCloud::get_schema(),
        "foxglove.FrameTransforms" => FrameTransforms::get_schema(),
        "foxglove.JointStates" => JointStates::get_schema(),
        "foxglove.SceneUpdate" => SceneUpdate::get_schema(),
        "foxglove.Log" => Log::get_schema(),
        _ => None,
    }?;
    Some((schema.name, schema.encoding, schema.data.into_owned()))
}

/// Topic indices into [`MCAP_TOPICS`].
const RGB: usize = 0;
const DEPTH: usize = 1;
const CALIBRATION: usize = 2;
const POINTS: usize = 3;
const COMPLETED: usize = 4;
const TF: usize = 5;
const JOINTS: usize = 6;
const SCENE: usize = 7;
const TRUTH: usize = 8;
const ESTIMATE: usize = 9;
const EVENTS: usize = 10;

fn transform(nanos: u64, child: &str, p: &Isometry3<f64>) -> FrameTransform {
    let Pose {
        position,
        orientation,
    } = pose(p);
    FrameTransform {
        timestamp: Some(stamp(nanos)),
        parent_frame_id: WORLD_FRAME.into(),
        child_frame_id: child.into(),
        translation: position,
        rotation: orientation,
    }
}

/// The metadata key of an entity's object category.
pub const CATEGORY_KEY: &str = "category";

fn category_metadata(category: Category) -> Vec<KeyValuePair> {
    vec![KeyValuePair {
        key: CATEGORY_KEY.into(),
        value: category.name().into(),
    }]
}

/// One entity per box, `PREFIX/NAME`, with its category in the metadata.
fn box_entities(
    nanos: u64,
    prefix: &str,
    boxes: &[LoggedBox],
    color: impl Fn(&LoggedBox) -> Color,
) -> Vec<SceneEntity> {
    boxes
        .iter()
        .map(|b| SceneEntity {
            timestamp: Some(stamp(nanos)),
            frame_id: WORLD_FRAME.into(),
            id: format!("{prefix}/{}", b.name),
            metadata: category_metadata(b.category),
            cubes: vec![CubePrimitive {
                pose: Some(pose(&b.world_from_box)),
                size: Some(Vector3 {
                    x: b.size_m[0],
                    y: b.size_m[1],
                    z: b.size_m[2],
                }),
                color: Some(color(b)),
            }],
            ..Default::default()
        })
        .collect()
}

fn mesh_entity(
    nanos: u64,
    frame: &str,
    id: String,
    vertices: &[[f32; 3]],
    triangles: &[[u32; 3]],
    color: Color,
) -> SceneEntity {
    SceneEntity {
        timestamp: Some(stamp(nanos)),
        frame_id: frame.into(),
        id,
        frame_locked: true,
        triangles: vec![TriangleListPrimitive {
            pose: Some(pose(&Isometry3::identity())),
            points: vertices
                .iter()
                .map(|p| foxglove::messages::Point3 {
                    x: p[0] as f64,
                    y: p[1] as f64,
                    z: p[2] as f64,
                })
                .collect(),
            color: Some(color),
            indices: triangles.iter().flatten().copied().collect(),
            ..Default::default()
        }],
        ..Default::default()
    }
}

/// Points in the camera frame with their colours: x, y, z as f32 and RGBA as u8, 16 bytes
/// each.
fn point_cloud(nanos: u64, points: &[[f32; 3]], colors: &[[u8; 3]]) -> PointCloud {
    use packed_element_field::NumericType::{Float32, Uint8};
    let field =
        |name: &str, offset: u32, kind: packed_element_field::NumericType| PackedElementField {
            name: name.into(),
            offset,
            r#type: kind as i32,
        };
    let mut data = Vec::with_capacity(points.len() * 16);
    for (p, c) in points.iter().zip(colors) {
        for x in p {
            data.extend_from_slice(&x.to_le_bytes());
        }
        data.extend_from_slice(&[c[0], c[1], c[2], 255]);
    }
    PointCloud {
        timestamp: Some(stamp(nanos)),
        frame_id: HEAD_CAMERA_FRAME.into(),
        pose: Some(pose(&Isometry3::identity())),
        point_stride: 16,
        fields: vec![
            field("x", 0, Float32),
            field("y", 4, Float32),
            field("z", 8, Float32),
            field("red", 12, Uint8),
            field("green", 13, Uint8),
            field("blue", 14, Uint8),
            field("alpha", 15, Uint8),
        ],
        data: data.into(),
    }
}

impl Sink for McapSink {
    fn scene(&mut self, scene: &StaticScene) -> Result<(), String> {
        let mut entities: Vec<SceneEntity> = scene
            .links
            .iter()
            .enumerate()
            .map(|(k, l)| {
                mesh_entity(
                    0,
                    &l.link,
                    format!("robot/{}/{k}", l.link),
                    &l.vertices,
                    &l.triangles,
                    colour(l.albedo, 1.0),
                )
            })
            .collect();
        entities.extend(scene.objects.iter().map(|o| SceneEntity {
            metadata: category_metadata(o.category),
            ..mesh_entity(
                0,
                &o.name,
                format!("objects/{}", o.name),
                &o.vertices,
                &o.triangles,
                colour(o.tint, 0.35),
            )
        }));
        if let Some(table) = &scene.table {
            let [sx, sy, sz] = table.size_m;
            let [cx, cy] = table.centre_xy_m;
            entities.push(SceneEntity {
                timestamp: Some(stamp(0)),
                frame_id: WORLD_FRAME.into(),
                id: "table".into(),
                cubes: vec![CubePrimitive {
                    pose: Some(pose(&Isometry3::translation(cx, cy, sz / 2.0))),
                    size: Some(Vector3 {
                        x: sx,
                        y: sy,
                        z: sz,
                    }),
                    color: Some(colour([0.55, 0.42, 0.3], 1.0)),
                }],
                ..Default::default()
            });
        }
        self.write(
            SCENE,
            0,
            &SceneUpdate {
                deletions: vec![],
                entities,
            },
        )
    }

    fn snapshot(&mut self, s: &Snapshot) -> Result<(), String> {
        let t = nanos(s.time_secs);
        let transforms = s
            .frames
            .iter()
            .map(|(name, p)| transform(t, name, p))
            .collect();
        self.write(TF, t, &FrameTransforms { transforms })?;
        let joints = s
            .joints
            .iter()
            .map(|(name, q, v)| JointState {
                name: name.clone(),
                position: Some(*q),
                velocity: Some(*v),
                ..Default::default()
            })
            .collect();
        self.write(
            JOINTS,
            t,
            &JointStates {
                timestamp: Some(stamp(t)),
                joints,
            },
        )?;
        if !s.water.is_empty() {
            let d = 2.0 * s.water_radius_m;
            let water = SceneEntity {
                timestamp: Some(stamp(t)),
                frame_id: WORLD_FRAME.into(),
                id: "water".into(),
                spheres: s
                    .water
                    .iter()
                    .map(|p| SpherePrimitive {
                        pose: Some(pose(&Isometry3::translation(p.x, p.y, p.z))),
                        size: Some(Vector3 { x: d, y: d, z: d }),
                        color: Some(colour([0.2, 0.45, 0.95], 0.9)),
                    })
                    .collect(),
                ..Default::default()
            };
            self.write(
                SCENE,
                t,
                &SceneUpdate {
                    deletions: vec![],
                    entities: vec![water],
                },
            )?;
        }
        Ok(())
    }

    fn camera(&mut self, shot: &CameraShot) -> Result<(), String> {
        let t = nanos(shot.time_secs);
        let frame = &shot.frame;
        let c = &frame.camera;
        let (w, h) = (c.width_px, c.height_px);
        self.write(
            TF,
            t,
            &FrameTransforms {
                transforms: vec![transform(t, HEAD_CAMERA_FRAME, &frame.world_from_camera)],
            },
        )?;
        self.write(
            CALIBRATION,
            t,
            &CameraCalibration {
                timestamp: Some(stamp(t)),
                frame_id: HEAD_CAMERA_FRAME.into(),
                width: w,
                height: h,
                distortion_model: "plumb_bob".into(),
                d: vec![0.0; 5],
                k: vec![c.fx, 0.0, c.cx, 0.0, c.fy, c.cy, 0.0, 0.0, 1.0],
                r: vec![1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
                p: vec![
                    c.fx, 0.0, c.cx, 0.0, 0.0, c.fy, c.cy, 0.0, 0.0, 0.0, 1.0, 0.0,
                ],
            },
        )?;
        self.write(
            RGB,
            t,
            &RawImage {
                timestamp: Some(stamp(t)),
                frame_id: HEAD_CAMERA_FRAME.into(),
                width: w,
                height: h,
                encoding: "rgb8".into(),
                step: 3 * w,
                data: frame
                    .rgb
                    .iter()
                    .flatten()
                    .copied()
                    .collect::<Vec<u8>>()
                    .into(),
            },
        )?;
        self.write(
            DEPTH,
            t,
            &RawImage {
                timestamp: Some(stamp(t)),
                frame_id: HEAD_CAMERA_FRAME.into(),
                width: w,
                height: h,
                encoding: "32FC1".into(),
                step: 4 * w,
                data: frame
                    .depth_raw
                    .iter()
                    .flat_map(|d| d.to_le_bytes())
                    .collect::<Vec<u8>>()
                    .into(),
            },
        )?;
        self.write(
            COMPLETED,
            t,
            &point_cloud(t, &shot.completed, &shot.completed_colors),
        )?;
        self.write(POINTS, t, &point_cloud(t, &shot.points, &shot.colors))
    }

    fn boxes(
        &mut self,
        time_secs: f64,
        truth: &[LoggedBox],
        estimate: &[LoggedBox],
    ) -> Result<(), String> {
        let t = nanos(time_secs);
        let white = |_: &LoggedBox| colour([1.0, 1.0, 1.0], 0.25);
        let by_category = |b: &LoggedBox| {
            let [r, g, bl] = category_colour(b.category);
            Color {
                r: r as f64 / 255.0,
                g: g as f64 / 255.0,
                b: bl as f64 / 255.0,
                a: 0.5,
            }
        };
        self.write(
            TRUTH,
            t,
            &SceneUpdate {
                deletions: vec![],
                entities: box_entities(t, "truth", truth, white),
            },
        )?;
        self.write(
            ESTIMATE,
            t,
            &SceneUpdate {
                deletions: vec![],
                entities: box_entities(t, "estimate", estimate, by_category),
            },
        )
    }

    fn event(&mut self, time_secs: f64, level: EventLevel, text: &str) -> Result<(), String> {
        let t = if time_secs.is_finite() {
            nanos(time_secs)
        } else {
            self.last_nanos
        };
        let level = match level {
            EventLevel::Info => log::Level::Info,
            EventLevel::Warning => log::Level::Warning,
            EventLevel::Error => log::Level::Error,
        };
        self.write(
            EVENTS,
            t,
            &Log {
                timestamp: Some(stamp(t)),
                level: level as i32,
                message: text.into(),
                name: "clearbench".into(),
                ..Default::default()
            },
        )
    }

    fn finish(&mut self) -> Result<(), String> {
        let Some(mut writer) = self.writer.take() else {
            return Ok(());
        };
        writer
            .finish()
            .map_err(|e| format!("cannot finish {}: {e}", self.path))?;
        use std::io::Write;
        writer
            .into_inner()
            .flush()
            .map_err(|e| format!("cannot finish {}: {e}", self.path))
    }
}
