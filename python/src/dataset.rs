//! A clearbench dataset (`clearbench dataset --out DIR`) image by image as NumPy arrays.

use std::path::PathBuf;

use clearbench_perception::data::dataset::{DatasetInfo, RgbdImage};
use numpy::{PyArray1, PyArrayMethods};
use pyo3::exceptions::{PyIndexError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

/// The images of a dataset folder; `len()` and `[k]`, usable as a PyTorch map-style dataset.
#[pyclass(module = "clearbench._native")]
pub struct Dataset {
    dir: PathBuf,
    info: DatasetInfo,
}

/// A row-major 4×4 matrix of a stored pose.
fn matrix(pose: &clearbench_perception::data::dataset::Pose) -> Vec<f64> {
    let m = pose.isometry().to_homogeneous();
    (0..4)
        .flat_map(|r| (0..4).map(move |c| m[(r, c)]))
        .collect()
}

#[pymethods]
impl Dataset {
    #[new]
    fn new(dir: PathBuf) -> PyResult<Self> {
        let info = DatasetInfo::read(&dir)
            .map_err(|e| PyValueError::new_err(format!("{}: {e}", dir.display())))?;
        Ok(Self { dir, info })
    }

    fn __len__(&self) -> usize {
        self.info.images
    }

    /// Image `index` (negative counts from the end): `rgb` `[h, w, 3]` uint8, `depth_raw`
    /// and `depth_gt` `[h, w]` float32 (m, 0 = none), `normal` `[h, w, 3]` float32 (camera
    /// frame), `instance` and `category` `[h, w]` uint8 (0 = none), `intrinsics` `[3, 3]`,
    /// `world_from_camera` `[4, 4]`, and `objects`: per object its `id`, `instance`,
    /// `category`, `size` (m), `camera_from_object` and `world_from_object` (`[4, 4]`) and
    /// `visible_pixels`.
    fn __getitem__<'py>(&self, py: Python<'py>, index: isize) -> PyResult<Bound<'py, PyDict>> {
        let n = self.info.images as isize;
        let k = if index < 0 { index + n } else { index };
        if !(0..n).contains(&k) {
            return Err(PyIndexError::new_err(format!(
                "image {index} of a dataset of {n}"
            )));
        }
        let dir = DatasetInfo::image_dir(&self.dir, k as usize);
        let image = py
            .detach(|| RgbdImage::read(&dir))
            .map_err(|e| PyValueError::new_err(format!("{}: {e}", dir.display())))?;
        let (h, w) = (image.meta.height as usize, image.meta.width as usize);
        let d = PyDict::new(py);
        let rgb: Vec<u8> = image.rgb.iter().flatten().copied().collect();
        d.set_item("rgb", PyArray1::from_vec(py, rgb).reshape([h, w, 3])?)?;
        d.set_item(
            "depth_raw",
            PyArray1::from_vec(py, image.depth_raw).reshape([h, w])?,
        )?;
        d.set_item(
            "depth_gt",
            PyArray1::from_vec(py, image.depth_gt).reshape([h, w])?,
        )?;
        let normal: Vec<f32> = image.normal.iter().flatten().copied().collect();
        d.set_item("normal", PyArray1::from_vec(py, normal).reshape([h, w, 3])?)?;
        d.set_item(
            "instance",
            PyArray1::from_vec(py, image.instance).reshape([h, w])?,
        )?;
        d.set_item(
            "category",
            PyArray1::from_vec(py, image.category).reshape([h, w])?,
        )?;
        d.set_item(
            "intrinsics",
            PyArray1::from_vec(py, image.meta.k.concat()).reshape([3, 3])?,
        )?;
        d.set_item(
            "world_from_camera",
            PyArray1::from_vec(py, matrix(&image.meta.world_from_camera)).reshape([4, 4])?,
        )?;
        let objects = PyList::empty(py);
        for o in &image.meta.objects {
            let od = PyDict::new(py);
            od.set_item("id", o.id)?;
            od.set_item("instance", &o.instance)?;
            od.set_item("category", &o.category)?;
            od.set_item("size", o.scale.to_vec())?;
            od.set_item(
                "camera_from_object",
                PyArray1::from_vec(py, matrix(&o.camera_from_object)).reshape([4, 4])?,
            )?;
            od.set_item(
                "world_from_object",
                PyArray1::from_vec(py, matrix(&o.world_from_object)).reshape([4, 4])?,
            )?;
            od.set_item("visible_pixels", o.visible_pixels)?;
            objects.append(od)?;
        }
        d.set_item("objects", objects)?;
        d.set_item("index", image.meta.index)?;
        Ok(d)
    }

    /// `dataset.json`: split, seed, images, sensor profile, categories.
    #[getter]
    fn info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("split", &self.info.split)?;
        d.set_item("seed", self.info.seed)?;
        d.set_item("images", self.info.images)?;
        d.set_item("profile", &self.info.profile)?;
        d.set_item("categories", self.info.categories.clone())?;
        Ok(d)
    }
}
