//! Observations and detections to and from NumPy arrays and Python dicts.

use clearbench_perception::core::pose_geometry::rigid_transform;
use clearbench_perception::{CATEGORY_NAMES, Detection, Mask, Observation};
use clearbench_tasks::gym::{EnvObservation, StepInfo};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// One array of an observation: its values and shape.
pub(crate) enum Field {
    F32(Vec<f32>, Vec<usize>),
    U8(Vec<u8>, Vec<usize>),
}

impl Field {
    fn f32(values: impl IntoIterator<Item = f64>, shape: &[usize]) -> Self {
        Field::F32(
            values.into_iter().map(|v| v as f32).collect(),
            shape.to_vec(),
        )
    }

    /// The array with `batch` prepended to its shape (`None`: as is).
    fn into_py<'py>(self, py: Python<'py>, batch: Option<usize>) -> PyResult<Bound<'py, PyAny>> {
        let shape = |s: Vec<usize>| -> Vec<usize> { batch.into_iter().chain(s).collect() };
        Ok(match self {
            Field::F32(v, s) => PyArray1::from_vec(py, v).reshape(shape(s))?.into_any(),
            Field::U8(v, s) => PyArray1::from_vec(py, v).reshape(shape(s))?.into_any(),
        })
    }

    /// Appends `other`'s values (same kind) to this one's.
    fn extend(&mut self, other: Field) {
        match (self, other) {
            (Field::F32(a, _), Field::F32(b, _)) => a.extend(b),
            (Field::U8(a, _), Field::U8(b, _)) => a.extend(b),
            _ => {}
        }
    }
}

/// The named arrays of `o`, in a fixed order.
pub(crate) fn fields(o: &EnvObservation) -> Vec<(&'static str, Field)> {
    let mut out = vec![
        ("qpos", Field::f32(o.qpos, &[10])),
        ("qvel", Field::f32(o.qvel, &[10])),
        ("ee_pose", Field::f32(o.ee_pose, &[7])),
    ];
    if let Some(s) = &o.state {
        out.push(("object_pose", Field::f32(s.object_pose, &[7])));
        out.push(("goal", Field::f32(s.goal, &[3])));
    }
    if let Some(image) = &o.rgbd {
        let (h, w) = (image.height_px as usize, image.width_px as usize);
        out.push(("rgb", Field::U8(image.rgb.clone(), vec![h, w, 3])));
        out.push(("depth", Field::F32(image.depth_m.clone(), vec![h, w])));
        out.push(("intrinsics", Field::f32(image.k.concat(), &[3, 3])));
        out.push((
            "world_from_camera",
            Field::f32(image.world_from_camera.concat(), &[4, 4]),
        ));
    }
    if let Some(p) = &o.points {
        let n = p.xyz.len() / 3;
        out.push(("xyz", Field::F32(p.xyz.clone(), vec![n, 3])));
        out.push(("rgb", Field::U8(p.rgb.clone(), vec![n, 3])));
    }
    out
}

/// `o` as a dict of arrays.
pub(crate) fn observation_dict<'py>(
    py: Python<'py>,
    o: &EnvObservation,
) -> PyResult<Bound<'py, PyDict>> {
    let dict = PyDict::new(py);
    for (name, field) in fields(o) {
        dict.set_item(name, field.into_py(py, None)?)?;
    }
    Ok(dict)
}

/// `all` stacked key by key into a dict of arrays with a leading batch axis.
pub(crate) fn stacked_dict<'py>(
    py: Python<'py>,
    all: &[EnvObservation],
) -> PyResult<Bound<'py, PyDict>> {
    let mut stacked: Vec<(&'static str, Field)> = Vec::new();
    for (k, o) in all.iter().enumerate() {
        for (j, (name, field)) in fields(o).into_iter().enumerate() {
            if k == 0 {
                stacked.push((name, field));
            } else if let Some((_, into)) = stacked.get_mut(j) {
                into.extend(field);
            }
        }
    }
    let dict = PyDict::new(py);
    for (name, field) in stacked {
        dict.set_item(name, field.into_py(py, Some(all.len()))?)?;
    }
    Ok(dict)
}

/// `info` and the episode's id as a dict.
pub(crate) fn info_dict<'py>(
    py: Python<'py>,
    info: &StepInfo,
    id: &(usize, u64, String),
) -> PyResult<Bound<'py, PyDict>> {
    let dict = PyDict::new(py);
    dict.set_item("success", info.success)?;
    dict.set_item("is_grasped", info.grasped)?;
    dict.set_item("reach_m", info.reach_m)?;
    dict.set_item("progress", info.progress)?;
    dict.set_item("elapsed_steps", info.steps)?;
    dict.set_item("episode", id.0)?;
    dict.set_item("episode_seed", id.1)?;
    dict.set_item("instance", &id.2)?;
    Ok(dict)
}

/// An estimator's view of an observation: `rgb` `[h, w, 3]` uint8, `depth` `[h, w]` float32
/// (raw sensor depth, m, 0 = none), `intrinsics` `[3, 3]` and `world_from_camera` `[4, 4]`
/// float64, `time` in s.
pub(crate) fn estimator_observation<'py>(
    py: Python<'py>,
    o: &Observation,
) -> PyResult<Bound<'py, PyDict>> {
    let (h, w) = (o.height_px as usize, o.width_px as usize);
    let dict = PyDict::new(py);
    let rgb: Vec<u8> = o.rgb.iter().flatten().copied().collect();
    dict.set_item("rgb", PyArray1::from_vec(py, rgb).reshape([h, w, 3])?)?;
    dict.set_item(
        "depth",
        PyArray1::from_vec(py, o.depth_m.clone()).reshape([h, w])?,
    )?;
    dict.set_item(
        "intrinsics",
        PyArray1::from_vec(py, o.k.concat()).reshape([3, 3])?,
    )?;
    let m = o.world_from_camera.to_homogeneous();
    let rows: Vec<f64> = (0..4)
        .flat_map(|r| (0..4).map(move |c| m[(r, c)]))
        .collect();
    dict.set_item(
        "world_from_camera",
        PyArray1::from_vec(py, rows).reshape([4, 4])?,
    )?;
    dict.set_item("time", o.time_secs)?;
    Ok(dict)
}

/// `d` as the dict an estimator returns: `category` (name), `score`, `mask` `[h, w]` bool,
/// `position` (m) and `quaternion` `[x, y, z, w]` of `world_from_object`, `size` (m).
pub(crate) fn detection_dict<'py>(
    py: Python<'py>,
    d: &Detection,
    height_px: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let dict = PyDict::new(py);
    dict.set_item("category", d.category_name())?;
    dict.set_item("score", d.score)?;
    let width = d.mask.width_px as usize;
    dict.set_item(
        "mask",
        PyArray1::from_vec(py, d.mask.pixels.clone()).reshape([height_px, width])?,
    )?;
    let t = d.world_from_object.translation.vector;
    let q = d.world_from_object.rotation.coords;
    dict.set_item("position", vec![t.x, t.y, t.z])?;
    dict.set_item("quaternion", vec![q.x, q.y, q.z, q.w])?;
    dict.set_item("size", d.size_m.to_vec())?;
    Ok(dict)
}

/// A `ValueError` naming `key` of a detection.
fn bad(key: &str, why: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(format!("detection[{key:?}]: {why}"))
}

/// A 4×4 pose of a detection, rigid within 1e-6.
fn pose_matrix(value: &Bound<'_, PyAny>, key: &str) -> PyResult<Isometry3<f64>> {
    let rows: Vec<Vec<f64>> = value
        .call_method0("tolist")
        .unwrap_or_else(|_| value.clone())
        .extract()
        .map_err(|e| bad(key, format!("expected a 4x4 matrix ({e})")))?;
    if rows.len() != 4 || rows.iter().any(|r| r.len() != 4) {
        return Err(bad(key, "expected a 4x4 matrix"));
    }
    let m: [[f64; 4]; 4] = std::array::from_fn(|r| std::array::from_fn(|c| rows[r][c]));
    rigid_transform(&m).map_err(|why| bad(key, why))
}

/// Floats of `key` in `dict`, exactly `n` of them.
fn floats(dict: &Bound<'_, PyAny>, key: &str, n: usize) -> PyResult<Vec<f64>> {
    let value = dict.get_item(key)?;
    let v: Vec<f64> = value
        .call_method0("tolist")
        .unwrap_or(value)
        .extract()
        .map_err(|e| bad(key, format!("expected {n} numbers ({e})")))?;
    if v.len() != n {
        return Err(bad(key, format!("{} numbers, expected {n}", v.len())));
    }
    if v.iter().any(|x| !x.is_finite()) {
        return Err(bad(key, "not finite"));
    }
    Ok(v)
}

/// Whether `dict` has `key`.
fn has(dict: &Bound<'_, PyAny>, key: &str) -> bool {
    dict.call_method1("__contains__", (key,))
        .and_then(|b| b.extract::<bool>())
        .unwrap_or(false)
}

/// One detection returned by a Python estimator for `o` (see [`detection_dict`] for the
/// keys; instead of `position` and `quaternion`, `world_from_object` or `camera_from_object`
/// may give the pose as a 4×4 matrix). Without a `mask`, the detection's mask is the image
/// of its box.
pub(crate) fn detection_from_py(d: &Bound<'_, PyAny>, o: &Observation) -> PyResult<Detection> {
    let category_value = d
        .get_item("category")
        .map_err(|_| bad("category", "missing"))?;
    let category = match category_value.extract::<usize>() {
        Ok(k) if k < CATEGORY_NAMES.len() => k,
        Ok(k) => return Err(bad("category", format!("index {k} of {CATEGORY_NAMES:?}"))),
        Err(_) => {
            let name: String = category_value
                .extract()
                .map_err(|_| bad("category", "expected a name or an index"))?;
            CATEGORY_NAMES
                .iter()
                .position(|n| *n == name)
                .ok_or_else(|| {
                    bad(
                        "category",
                        format!("{name:?} is not one of {CATEGORY_NAMES:?}"),
                    )
                })?
        }
    };
    let score = if has(d, "score") {
        let s: f64 = d
            .get_item("score")?
            .extract()
            .map_err(|e| bad("score", e))?;
        if !(0.0..=1.0).contains(&s) {
            return Err(bad("score", format!("{s} is not in [0, 1]")));
        }
        s as f32
    } else {
        1.0
    };
    let size = floats(d, "size", 3)?;
    if size.iter().any(|s| *s <= 0.0) {
        return Err(bad("size", "expected sizes > 0 m"));
    }
    let world_from_object = if has(d, "position") {
        let t = floats(d, "position", 3)?;
        let q = floats(d, "quaternion", 4)?;
        let quaternion = Quaternion::new(q[3], q[0], q[1], q[2]);
        let norm = quaternion.norm();
        if norm < 1e-9 {
            return Err(bad("quaternion", "zero"));
        }
        // A unit quaternion is taken as is, so that poses round-trip exactly.
        let rotation = if (norm - 1.0).abs() < 1e-12 {
            UnitQuaternion::new_unchecked(quaternion)
        } else {
            UnitQuaternion::from_quaternion(quaternion)
        };
        Isometry3::from_parts(Translation3::new(t[0], t[1], t[2]), rotation)
    } else if has(d, "world_from_object") {
        pose_matrix(&d.get_item("world_from_object")?, "world_from_object")?
    } else if has(d, "camera_from_object") {
        o.world_from_camera * pose_matrix(&d.get_item("camera_from_object")?, "camera_from_object")?
    } else {
        return Err(bad(
            "position",
            "missing: give position and quaternion, world_from_object or camera_from_object",
        ));
    };
    let size_m = [size[0], size[1], size[2]];
    let mask = if has(d, "mask") && !d.get_item("mask")?.is_none() {
        mask_from_py(&d.get_item("mask")?, o)?
    } else {
        box_mask(o, &world_from_object, size_m)
    };
    Ok(Detection {
        category,
        score,
        mask,
        world_from_object,
        size_m,
    })
}

/// A mask `[h, w]` of bools (or numbers, non-zero in the mask) for `o`.
fn mask_from_py(value: &Bound<'_, PyAny>, o: &Observation) -> PyResult<Mask> {
    let np = value.py().import("numpy")?;
    let array = np.call_method1("asarray", (value, "bool"))?;
    let array: PyReadonlyArrayDyn<'_, bool> = array.extract().map_err(|e| bad("mask", e))?;
    let shape = array.shape().to_vec();
    if shape != [o.height_px as usize, o.width_px as usize] {
        return Err(bad(
            "mask",
            format!(
                "shape {shape:?}, expected [{}, {}] (the image's)",
                o.height_px, o.width_px
            ),
        ));
    }
    Ok(Mask {
        width_px: o.width_px,
        pixels: array.as_array().iter().copied().collect(),
    })
}

/// The image of the box `size_m` at `world_from_object` in `o`'s camera: the convex hull of
/// its projected corners (corners behind the camera are left out).
fn box_mask(o: &Observation, world_from_object: &Isometry3<f64>, size_m: [f64; 3]) -> Mask {
    let camera_from_object = o.world_from_camera.inverse() * world_from_object;
    let mut corners: Vec<[f64; 2]> = Vec::new();
    for k in 0..8 {
        let sign = |bit: usize| if k & bit == 0 { -0.5 } else { 0.5 };
        let p = camera_from_object
            * nalgebra::Point3::new(
                sign(1) * size_m[0],
                sign(2) * size_m[1],
                sign(4) * size_m[2],
            );
        if p.z > 1e-3 {
            corners.push([
                o.k[0][0] * p.x / p.z + o.k[0][2],
                o.k[1][1] * p.y / p.z + o.k[1][2],
            ]);
        }
    }
    let hull = convex_hull(corners);
    let (w, h) = (o.width_px as usize, o.height_px as usize);
    let mut pixels = vec![false; w * h];
    if hull.len() >= 3 {
        for (i, pixel) in pixels.iter_mut().enumerate() {
            let p = [(i % w) as f64, (i / w) as f64];
            *pixel = hull
                .iter()
                .zip(hull.iter().cycle().skip(1))
                .all(|(a, b)| (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]) >= 0.0);
        }
    }
    Mask {
        width_px: o.width_px,
        pixels,
    }
}

/// The convex hull of `points`, counter-clockwise in image coordinates (Andrew's monotone
/// chain).
fn convex_hull(mut points: Vec<[f64; 2]>) -> Vec<[f64; 2]> {
    points.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    points.dedup();
    if points.len() < 3 {
        return points;
    }
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    let mut hull: Vec<[f64; 2]> = Vec::new();
    for pass in 0..2 {
        let start = hull.len();
        let ordered: Vec<[f64; 2]> = if pass == 0 {
            points.clone()
        } else {
            points.iter().rev().copied().collect()
        };
        for p in ordered {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0
            {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop();
    }
    hull
}

/// The detections an estimator returned: a list (or other sequence) of dicts.
pub(crate) fn detections_from_py(
    value: &Bound<'_, PyAny>,
    o: &Observation,
) -> PyResult<Vec<Detection>> {
    let items: Vec<Bound<'_, PyAny>> = value
        .try_iter()
        .map_err(|_| PyValueError::new_err("the estimator must return a list of detections"))?
        .collect::<PyResult<_>>()?;
    items
        .iter()
        .enumerate()
        .map(|(k, d)| {
            detection_from_py(d, o)
                .map_err(|e| PyValueError::new_err(format!("detection {k}: {}", e.value(d.py()))))
        })
        .collect()
}
