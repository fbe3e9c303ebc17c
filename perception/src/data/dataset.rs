//! The clearbench RGB-D dataset format: folders of PNG images and JSON, BOP-like, readable by
//! any tool with a PNG and a JSON parser.
//!
//! ```text
//! DIR/
//!   dataset.json              DatasetInfo: format, split, seed, image count, camera, categories
//!   images/000000/
//!     rgb.png                 8-bit RGB
//!     depth_raw.png           16-bit grey, sensor depth in mm along the optical axis, 0 = none
//!     depth_gt.png            16-bit grey, true depth of the first surface (glass included), mm
//!     normals.png             16-bit RGB, true unit normal in the camera frame (x right, y down,
//!                             z forward), component c stored as round((c + 1) / 2 · 65535);
//!                             0, 0, 0 where no surface was hit
//!     instance.png            8-bit grey, object id (1-based, as in meta.json), 0 elsewhere;
//!                             non-zero exactly on the transparent pixels
//!     category.png            8-bit grey, category id (1 bowl, 2 water_cup, 3 wine_cup), 0 elsewhere
//!     meta.json               ImageMeta: K, world_from_camera, and per object its pose in the
//!                             camera and the world, 3D scale, category, instance, 2D box
//!   images/000001/ ...
//! ```
//!
//! Poses are `{"position": [x, y, z], "quaternion": [x, y, z, w]}` in metres. An image folder
//! is complete once its `meta.json` exists: writers put it there last.

use std::fs;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};

use crate::core::error::PerceptionError;

/// Category names by id - 1 (ids are 1-based; 0 is background).
pub const CATEGORY_NAMES: [&str; 3] = ["bowl", "water_cup", "wine_cup"];

/// The `format` field of `dataset.json`.
pub const FORMAT: &str = "clearbench-rgbd";

/// The version of the format this crate writes and reads.
pub const FORMAT_VERSION: u32 = 1;

/// A rigid pose as stored in JSON.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Pose {
    /// Translation, m.
    pub position: [f64; 3],
    /// Rotation quaternion `[x, y, z, w]`.
    pub quaternion: [f64; 4],
}

impl Pose {
    /// No translation, no rotation.
    pub const IDENTITY: Pose = Pose {
        position: [0.0; 3],
        quaternion: [0.0, 0.0, 0.0, 1.0],
    };

    /// The pose of an isometry.
    pub fn from_isometry(iso: &Isometry3<f64>) -> Self {
        let (t, q) = (iso.translation.vector, iso.rotation.quaternion());
        Self {
            position: [t.x, t.y, t.z],
            quaternion: [q.i, q.j, q.k, q.w],
        }
    }

    /// The isometry of this pose (the quaternion is normalised).
    pub fn isometry(&self) -> Isometry3<f64> {
        let [x, y, z, w] = self.quaternion;
        Isometry3::from_parts(
            Translation3::new(self.position[0], self.position[1], self.position[2]),
            UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z)),
        )
    }
}

/// One object of an image, with its ground truth.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ObjectAnnotation {
    /// Id in `instance.png` (1-based).
    pub id: u8,
    /// Instance name, e.g. `wine_cup_10`.
    pub instance: String,
    /// Category name (one of [`CATEGORY_NAMES`]).
    pub category: String,
    /// 3D scale: the object's bounding box `[x, y, z]` in its own frame, m.
    pub scale: [f64; 3],
    /// Pose of the object's frame (origin at its box centre, z its symmetry axis) in the
    /// camera's optical frame.
    pub camera_from_object: Pose,
    /// Pose of the object in the world.
    pub world_from_object: Pose,
    /// `[u_min, v_min, u_max, v_max]` of its visible pixels (inclusive), or `None`.
    pub bbox: Option<[u32; 4]>,
    /// Visible pixels.
    pub visible_pixels: u32,
}

impl ObjectAnnotation {
    /// The category id (1-based), or 0 for an unknown name.
    pub fn category_id(&self) -> u8 {
        CATEGORY_NAMES
            .iter()
            .position(|&c| c == self.category)
            .map_or(0, |k| k as u8 + 1)
    }

    /// The category's index in [`CATEGORY_NAMES`] (0-based); an unknown name is an error.
    pub fn category_index(&self) -> Result<usize, PerceptionError> {
        CATEGORY_NAMES
            .iter()
            .position(|&c| c == self.category)
            .ok_or_else(|| {
                PerceptionError::Invalid(format!(
                    "object {}: unknown category {:?}",
                    self.id, self.category
                ))
            })
    }
}

/// The `meta.json` of one image.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ImageMeta {
    /// Position in the dataset.
    pub index: usize,
    /// Seed the image was made from.
    pub seed: u64,
    /// Width, px.
    pub width: u32,
    /// Height, px.
    pub height: u32,
    /// Intrinsics, row-major.
    #[serde(rename = "K")]
    pub k: [[f64; 3]; 3],
    /// The camera's optical frame in the world.
    pub world_from_camera: Pose,
    /// The objects in the scene (visible or not).
    pub objects: Vec<ObjectAnnotation>,
}

/// The JSON file at `path` as a `T`: an I/O error or a format error naming the file.
pub fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, PerceptionError> {
    let text = fs::read_to_string(path).map_err(|source| PerceptionError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    serde_json::from_str(&text).map_err(|e| PerceptionError::Format {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })
}

impl ImageMeta {
    /// Reads the `meta.json` of the image in `dir` (its annotations without its pixels).
    pub fn read(dir: &Path) -> Result<Self, PerceptionError> {
        read_json(&dir.join("meta.json"))
    }
}

/// `dataset.json`: what a dataset folder holds.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DatasetInfo {
    /// Always [`FORMAT`].
    pub format: String,
    /// [`FORMAT_VERSION`].
    pub version: u32,
    /// `train` or `test`: which object instances the scenes use.
    pub split: String,
    /// Seed of the whole dataset; image `k` is made from a seed derived from it and `k`.
    pub seed: u64,
    /// Number of images.
    pub images: usize,
    /// Depth sensor profile of `depth_raw.png`.
    pub profile: String,
    /// Category names by id - 1.
    pub categories: Vec<String>,
}

impl DatasetInfo {
    /// Reads `DIR/dataset.json`.
    pub fn read(dir: &Path) -> Result<Self, PerceptionError> {
        let path = dir.join("dataset.json");
        let info: DatasetInfo = read_json(&path)?;
        if info.format != FORMAT || info.version != FORMAT_VERSION {
            return Err(PerceptionError::Format {
                path,
                reason: format!(
                    "format {} version {}, expected {FORMAT} version {FORMAT_VERSION}",
                    info.format, info.version
                ),
            });
        }
        Ok(info)
    }

    /// The folder of image `index` in dataset `dir`.
    pub fn image_dir(dir: &Path, index: usize) -> PathBuf {
        dir.join("images").join(format!("{index:06}"))
    }
}

/// One image of the dataset, in memory. Depths are whole millimetres and normals 16-bit
/// quantised, exactly as stored, so that writing and reading give the same value back.
#[derive(Clone, Debug, PartialEq)]
pub struct RgbdImage {
    /// Annotations.
    pub meta: ImageMeta,
    /// sRGB colour, row-major.
    pub rgb: Vec<[u8; 3]>,
    /// Sensor depth, m (0 = no return).
    pub depth_raw: Vec<f32>,
    /// True depth, m (0 = nothing hit).
    pub depth_gt: Vec<f32>,
    /// True unit normals in the camera frame (zero where nothing was hit).
    pub normal: Vec<[f32; 3]>,
    /// Object id per pixel, 0 for none.
    pub instance: Vec<u8>,
    /// Category id per pixel, 0 for none.
    pub category: Vec<u8>,
}

/// Rounds a depth in metres to the stored millimetres.
pub fn quantise_depth(d: f32) -> f32 {
    (d as f64 * 1000.0).round().clamp(0.0, 65535.0) as f32 / 1000.0
}

fn normal_to_u16(c: f32) -> u16 {
    (((c as f64 + 1.0) / 2.0 * 65535.0).round()).clamp(0.0, 65535.0) as u16
}

fn normal_from_u16(v: u16) -> f32 {
    (v as f64 / 65535.0 * 2.0 - 1.0) as f32
}

/// Rounds a unit normal to the stored 16-bit values (a zero normal stays zero).
pub fn quantise_normal(n: [f32; 3]) -> [f32; 3] {
    if n == [0.0; 3] {
        return n;
    }
    n.map(|c| normal_from_u16(normal_to_u16(c)))
}

fn write_png(
    path: &Path,
    (w, h): (u32, u32),
    color: png::ColorType,
    depth: png::BitDepth,
    data: &[u8],
) -> Result<(), PerceptionError> {
    let io = |source| PerceptionError::Io {
        path: path.to_path_buf(),
        source,
    };
    let file = fs::File::create(path).map_err(io)?;
    let mut encoder = png::Encoder::new(BufWriter::new(file), w, h);
    encoder.set_color(color);
    encoder.set_depth(depth);
    let encoding = |e: png::EncodingError| PerceptionError::Io {
        path: path.to_path_buf(),
        source: std::io::Error::other(e),
    };
    let mut writer = encoder.write_header().map_err(encoding)?;
    writer.write_image_data(data).map_err(encoding)?;
    writer.finish().map_err(encoding)
}

/// Reads a PNG, checking its size, colour type and bit depth.
fn read_png(
    path: &Path,
    (w, h): (u32, u32),
    color: png::ColorType,
    depth: png::BitDepth,
) -> Result<Vec<u8>, PerceptionError> {
    let format = |reason: String| PerceptionError::Format {
        path: path.to_path_buf(),
        reason,
    };
    let file = fs::File::open(path).map_err(|source| PerceptionError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut decoder = png::Decoder::new(std::io::BufReader::new(file));
    decoder.set_transformations(png::Transformations::IDENTITY);
    let mut reader = decoder
        .read_info()
        .map_err(|e| format(format!("not a PNG: {e}")))?;
    let mut buf = vec![0; reader.output_buffer_size().unwrap_or(0)];
    let frame = reader
        .next_frame(&mut buf)
        .map_err(|e| format(format!("unreadable PNG: {e}")))?;
    if (frame.width, frame.height) != (w, h)
        || frame.color_type != color
        || frame.bit_depth != depth
    {
        return Err(format(format!(
            "{}×{} {:?} {:?}, expected {w}×{h} {color:?} {depth:?}",
            frame.width, frame.height, frame.color_type, frame.bit_depth
        )));
    }
    buf.truncate(frame.buffer_size());
    Ok(buf)
}

fn depth_to_png(depth: &[f32]) -> Vec<u8> {
    depth
        .iter()
        .flat_map(|&d| ((d as f64 * 1000.0).round().clamp(0.0, 65535.0) as u16).to_be_bytes())
        .collect()
}

fn u16_samples(bytes: &[u8]) -> impl Iterator<Item = u16> + '_ {
    bytes
        .chunks_exact(2)
        .map(|b| u16::from_be_bytes([b[0], b[1]]))
}

impl RgbdImage {
    /// Pixels per image.
    pub fn len(&self) -> usize {
        self.meta.width as usize * self.meta.height as usize
    }

    /// Whether the image has no pixel.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Writes the image into `dir` (created): the images first, `meta.json` last, each through
    /// a temporary name, so a folder with a `meta.json` is always complete.
    pub fn write(&self, dir: &Path) -> Result<(), PerceptionError> {
        let n = self.len();
        let lengths = [
            self.rgb.len(),
            self.depth_raw.len(),
            self.depth_gt.len(),
            self.normal.len(),
            self.instance.len(),
            self.category.len(),
        ];
        if lengths.iter().any(|&l| l != n) {
            return Err(PerceptionError::Invalid(format!(
                "image {}: channel lengths {lengths:?} do not match {}×{}",
                self.meta.index, self.meta.width, self.meta.height
            )));
        }
        fs::create_dir_all(dir).map_err(|source| PerceptionError::Io {
            path: dir.to_path_buf(),
            source,
        })?;
        let size = (self.meta.width, self.meta.height);
        let rgb: Vec<u8> = self.rgb.iter().flatten().copied().collect();
        let normals: Vec<u8> = self
            .normal
            .iter()
            .flat_map(|n| {
                let stored = if *n == [0.0; 3] {
                    [0u16; 3]
                } else {
                    n.map(normal_to_u16)
                };
                stored.into_iter().flat_map(u16::to_be_bytes)
            })
            .collect();
        let grey8 = (png::ColorType::Grayscale, png::BitDepth::Eight);
        let grey16 = (png::ColorType::Grayscale, png::BitDepth::Sixteen);
        let files: [(&str, (png::ColorType, png::BitDepth), Vec<u8>); 6] = [
            ("rgb.png", (png::ColorType::Rgb, png::BitDepth::Eight), rgb),
            ("depth_raw.png", grey16, depth_to_png(&self.depth_raw)),
            ("depth_gt.png", grey16, depth_to_png(&self.depth_gt)),
            (
                "normals.png",
                (png::ColorType::Rgb, png::BitDepth::Sixteen),
                normals,
            ),
            ("instance.png", grey8, self.instance.clone()),
            ("category.png", grey8, self.category.clone()),
        ];
        for (name, (color, depth), data) in files {
            let tmp = dir.join(format!(".{name}.part"));
            write_png(&tmp, size, color, depth, &data)?;
            rename(&tmp, &dir.join(name))?;
        }
        let meta = serde_json::to_string_pretty(&self.meta)
            .map_err(|e| PerceptionError::Invalid(format!("image {}: {e}", self.meta.index)))?;
        let tmp = dir.join(".meta.json.part");
        fs::write(&tmp, meta).map_err(|source| PerceptionError::Io {
            path: tmp.clone(),
            source,
        })?;
        rename(&tmp, &dir.join("meta.json"))
    }

    /// Whether `dir` holds a complete image (its `meta.json` is written last).
    pub fn is_complete(dir: &Path) -> bool {
        dir.join("meta.json").is_file()
    }

    /// Reads the image in `dir`, checking every file against `meta.json`.
    pub fn read(dir: &Path) -> Result<Self, PerceptionError> {
        let meta = ImageMeta::read(dir)?;
        let size = (meta.width, meta.height);
        let grey8 = |name: &str| {
            read_png(
                &dir.join(name),
                size,
                png::ColorType::Grayscale,
                png::BitDepth::Eight,
            )
        };
        let depth = |name: &str| -> Result<Vec<f32>, PerceptionError> {
            let bytes = read_png(
                &dir.join(name),
                size,
                png::ColorType::Grayscale,
                png::BitDepth::Sixteen,
            )?;
            Ok(u16_samples(&bytes).map(|mm| mm as f32 / 1000.0).collect())
        };
        let rgb = read_png(
            &dir.join("rgb.png"),
            size,
            png::ColorType::Rgb,
            png::BitDepth::Eight,
        )?
        .chunks_exact(3)
        .map(|c| [c[0], c[1], c[2]])
        .collect();
        let normal_bytes = read_png(
            &dir.join("normals.png"),
            size,
            png::ColorType::Rgb,
            png::BitDepth::Sixteen,
        )?;
        let samples: Vec<u16> = u16_samples(&normal_bytes).collect();
        let normal = samples
            .chunks_exact(3)
            .map(|c| {
                if c == [0, 0, 0] {
                    [0.0; 3]
                } else {
                    [c[0], c[1], c[2]].map(normal_from_u16)
                }
            })
            .collect();
        Ok(Self {
            rgb,
            depth_raw: depth("depth_raw.png")?,
            depth_gt: depth("depth_gt.png")?,
            normal,
            instance: grey8("instance.png")?,
            category: grey8("category.png")?,
            meta,
        })
    }
}

fn rename(from: &Path, to: &Path) -> Result<(), PerceptionError> {
    fs::rename(from, to).map_err(|source| PerceptionError::Io {
        path: to.to_path_buf(),
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn image() -> RgbdImage {
        let (w, h) = (5u32, 3u32);
        let n = (w * h) as usize;
        let normal = |k: usize| {
            if k.is_multiple_of(4) {
                [0.0; 3]
            } else {
                let v = nalgebra::Vector3::new(k as f32 - 7.0, 2.0, -5.0).normalize();
                quantise_normal([v.x, v.y, v.z])
            }
        };
        RgbdImage {
            meta: ImageMeta {
                index: 7,
                seed: 99,
                width: w,
                height: h,
                k: [[600.0, 0.0, 2.5], [0.0, 600.0, 1.5], [0.0, 0.0, 1.0]],
                world_from_camera: Pose {
                    position: [0.1, -0.2, 1.3],
                    quaternion: [0.0, 0.0, 0.0, 1.0],
                },
                objects: vec![ObjectAnnotation {
                    id: 1,
                    instance: "wine_cup_10".into(),
                    category: "wine_cup".into(),
                    scale: [0.067, 0.067, 0.167],
                    camera_from_object: Pose {
                        position: [0.0, 0.1, 0.9],
                        quaternion: [0.5, 0.5, 0.5, 0.5],
                    },
                    world_from_object: Pose {
                        position: [0.8, 0.0, 0.8],
                        ..Pose::IDENTITY
                    },
                    bbox: Some([1, 0, 3, 2]),
                    visible_pixels: 6,
                }],
            },
            rgb: (0..n).map(|k| [k as u8, 255 - k as u8, 7]).collect(),
            depth_raw: (0..n)
                .map(|k| {
                    if k.is_multiple_of(3) {
                        0.0
                    } else {
                        quantise_depth(0.5 + k as f32 * 0.0173)
                    }
                })
                .collect(),
            depth_gt: (0..n)
                .map(|k| quantise_depth(0.7 + k as f32 * 0.011))
                .collect(),
            normal: (0..n).map(normal).collect(),
            instance: (0..n).map(|k| (k % 2) as u8).collect(),
            category: (0..n).map(|k| (k % 2) as u8 * 3).collect(),
        }
    }

    #[test]
    fn an_image_reads_back_identical() -> Result<(), PerceptionError> {
        let dir = std::env::temp_dir().join(format!("clearbench-dataset-{}", std::process::id()));
        let original = image();
        assert!(!RgbdImage::is_complete(&dir));
        original.write(&dir)?;
        assert!(RgbdImage::is_complete(&dir));
        let back = RgbdImage::read(&dir)?;
        fs::remove_dir_all(&dir).ok();
        assert_eq!(back, original);
        Ok(())
    }

    #[test]
    fn a_wrong_sized_png_is_named() -> Result<(), PerceptionError> {
        let dir =
            std::env::temp_dir().join(format!("clearbench-dataset-bad-{}", std::process::id()));
        image().write(&dir)?;
        // Replace the instance mask with one of another size.
        write_png(
            &dir.join("instance.png"),
            (2, 2),
            png::ColorType::Grayscale,
            png::BitDepth::Eight,
            &[0; 4],
        )?;
        let err = RgbdImage::read(&dir)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        fs::remove_dir_all(&dir).ok();
        assert!(
            err.contains("instance.png") && err.contains("expected 5×3"),
            "{err}"
        );
        Ok(())
    }

    #[test]
    fn poses_convert_both_ways() {
        let iso = Isometry3::from_parts(
            Translation3::new(0.3, -0.1, 0.9),
            UnitQuaternion::from_euler_angles(0.3, -1.1, 2.0),
        );
        let back = Pose::from_isometry(&iso).isometry();
        assert!((back.translation.vector - iso.translation.vector).norm() < 1e-12);
        assert!(back.rotation.angle_to(&iso.rotation) < 1e-12);
    }
}
