//! Stage 1 of TransNet on object patches: the network inputs, depth completion followed by
//! surface normal estimation (`Ŝ = F_SN(F_D(I, D))`, the paper's equation 2), and the weights
//! on disk.
//!
//! Depth enters and leaves the networks normalised per patch: `(d − z₀) / DEPTH_SCALE_M`, where
//! the reference depth `z₀` is a low quantile ([`REFERENCE_QUANTILE`]) of the patch's valid
//! sensor depths: the table near the object, not the floor behind it when the object stands
//! near the table's edge (a median there can land metres away). `F_D` outputs a correction of
//! the sensor depth where the sensor returned off the object, and of `z₀` on the object and
//! wherever the sensor did not return. `F_SN` sees depth as
//! geometry: each pixel's depth back-projected along its ray (`d · K⁻¹p`, from the ray patch of
//! equation 1), relative to the point at `z₀` on the patch's mean ray and in the same units,
//! so that one network serves every crop scale and distance.

use std::path::{Path, PathBuf};

use burn::config::Config;
use burn::module::Module;
use burn::tensor::{Device, Tensor, TensorData};

use crate::PerceptionError;
use crate::nets::{DepthNet, DepthNetConfig, NormalNet, NormalNetConfig};
use crate::patch::Patch;
use crate::silhouette::Silhouette;

/// The device stage 1 trains and runs on: the first enabled backend, GPUs before the CPU (see
/// the crate's `cuda` and `wgpu` features), unless the `BURN_DEVICE` variable names one. On a
/// default build that is Burn's pure-Rust `flex` CPU backend.
pub fn compute_device() -> Device {
    Device::default()
}

/// Depth unit of the networks, m.
pub const DEPTH_SCALE_M: f32 = 0.1;
/// `F_D`'s input planes: RGB (3), sensor depth (1), depth valid (1), object mask (1).
pub const DEPTH_INPUT_CHANNELS: usize = 6;
/// `F_SN`'s input planes: back-projected point (3), object mask (1).
pub const NORMAL_INPUT_CHANNELS: usize = 4;
/// Normalised depths and points are clamped to ± this (0.5 m): the floor behind the table
/// matters to no object.
pub const INPUT_LIMIT: f32 = 5.0;

/// One patch made ready for the networks.
#[derive(Clone, Debug, PartialEq)]
pub struct Stage1Input {
    /// Side `S`, px.
    pub size: usize,
    /// Reference depth `z₀`, m.
    pub reference_depth_m: f32,
    /// `F_D`'s input, [`DEPTH_INPUT_CHANNELS`] planes.
    pub depth_input: Vec<f32>,
    /// What `F_D`'s output corrects, m: the sensor depth where valid off the object, else
    /// `z₀` (on glass the sensor may read the floor behind it); 1 plane.
    pub base_depth_m: Vec<f32>,
    /// `K⁻¹p` per pixel (z = 1), 3 planes.
    pub rays: Vec<f32>,
    /// Object mask, 1 plane.
    pub mask: Vec<f32>,
    /// The object's outline at full resolution.
    pub silhouette: Silhouette,
}

/// Quantile of the valid sensor depths of a patch taken as its reference depth `z₀`.
pub const REFERENCE_QUANTILE: f64 = 0.2;

/// The `q`-quantile of the positive, finite values, or `None`.
fn quantile(mut values: Vec<f32>, q: f64) -> Option<f32> {
    values.retain(|d| d.is_finite() && *d > 0.0);
    if values.is_empty() {
        return None;
    }
    let k = ((values.len() - 1) as f64 * q).round() as usize;
    let (_, x, _) = values.select_nth_unstable_by(k, f32::total_cmp);
    Some(*x)
}

impl Stage1Input {
    /// Prepares `patch`. Fails when the patch has no object pixel or no valid sensor depth at
    /// all (nothing to anchor the depth to), and on non-finite inputs.
    pub fn from_patch(patch: &Patch) -> Result<Self, PerceptionError> {
        let plane = patch.size * patch.size;
        if plane == 0 || patch.mask_pixels() == 0 {
            return Err(PerceptionError::Invalid(format!(
                "object {}: empty mask",
                patch.object_id
            )));
        }
        let finite = |v: &[f32]| v.iter().all(|x| x.is_finite());
        if !(finite(&patch.rgb) && finite(&patch.depth_raw) && finite(&patch.ray)) {
            return Err(PerceptionError::Invalid(format!(
                "object {}: the patch holds NaN or infinite values",
                patch.object_id
            )));
        }
        let z0 = quantile(patch.depth_raw.clone(), REFERENCE_QUANTILE).ok_or_else(|| {
            PerceptionError::Invalid(format!(
                "object {}: no valid sensor depth in its patch",
                patch.object_id
            ))
        })?;
        let mut depth_input = vec![0.0; DEPTH_INPUT_CHANNELS * plane];
        depth_input[..3 * plane].copy_from_slice(&patch.rgb);
        let mut base_depth_m = vec![z0; plane];
        for p in 0..plane {
            let d = patch.depth_raw[p];
            if d > 0.0 {
                depth_input[3 * plane + p] =
                    ((d - z0) / DEPTH_SCALE_M).clamp(-INPUT_LIMIT, INPUT_LIMIT);
                depth_input[4 * plane + p] = 1.0;
                if patch.mask[p] < 0.5 {
                    base_depth_m[p] = d;
                }
            }
        }
        depth_input[5 * plane..].copy_from_slice(&patch.mask);
        // Equation 1's ray is K⁻¹p / ‖K⁻¹p‖², whose z is 1 / ‖K⁻¹p‖²: dividing by it gives K⁻¹p.
        let mut rays = vec![0.0; 3 * plane];
        for p in 0..plane {
            let z = patch.ray[2 * plane + p];
            if z <= 0.0 {
                return Err(PerceptionError::Invalid(format!(
                    "object {}: a ray of the patch points away from the camera",
                    patch.object_id
                )));
            }
            for c in 0..3 {
                rays[c * plane + p] = patch.ray[c * plane + p] / z;
            }
        }
        Ok(Self {
            size: patch.size,
            reference_depth_m: z0,
            depth_input,
            base_depth_m,
            rays,
            mask: patch.mask.clone(),
            silhouette: patch.silhouette.clone(),
        })
    }

    /// Mirrors the patch left to right: the planes flip and so does the camera's x axis.
    pub fn mirrored(&self) -> Self {
        let s = self.size;
        let flip = |planes: &[f32], negate| mirror_planes(planes, s, negate);
        Self {
            size: s,
            reference_depth_m: self.reference_depth_m,
            depth_input: flip(&self.depth_input, None),
            base_depth_m: flip(&self.base_depth_m, None),
            rays: flip(&self.rays, Some(0)),
            mask: flip(&self.mask, None),
            silhouette: self.silhouette.mirrored(),
        }
    }
}

/// Mirrors channel-major planes left to right, negating plane `negate` (a normal's x).
pub fn mirror_planes(planes: &[f32], size: usize, negate: Option<usize>) -> Vec<f32> {
    let mut out = vec![0.0; planes.len()];
    for (c, (src, dst)) in planes
        .chunks_exact(size * size)
        .zip(out.chunks_exact_mut(size * size))
        .enumerate()
    {
        let sign = if Some(c) == negate { -1.0 } else { 1.0 };
        for i in 0..size {
            for j in 0..size {
                dst[i * size + j] = sign * src[i * size + (size - 1 - j)];
            }
        }
    }
    out
}

/// A batch of [`Stage1Input`]s as tensors.
#[derive(Clone, Debug)]
pub struct Stage1Batch {
    /// `[batch, DEPTH_INPUT_CHANNELS, s, s]`.
    pub depth_input: Tensor<4>,
    /// Reference depths, m: `[batch, 1, 1, 1]`.
    pub reference_depth_m: Tensor<4>,
    /// What `F_D` corrects, m: `[batch, 1, s, s]`.
    pub base_depth_m: Tensor<4>,
    /// `K⁻¹p`: `[batch, 3, s, s]`.
    pub rays: Tensor<4>,
    /// `[batch, 1, s, s]`.
    pub mask: Tensor<4>,
}

/// Stacks equal-length planes into a `[batch, channels, s, s]` tensor.
pub fn stack(planes: &[&[f32]], channels: usize, size: usize, device: &Device) -> Tensor<4> {
    let data: Vec<f32> = planes.iter().flat_map(|p| p.iter().copied()).collect();
    Tensor::from_data(
        TensorData::new(data, [planes.len(), channels, size, size]),
        device,
    )
}

impl Stage1Batch {
    /// Stacks `inputs`, which share one size.
    pub fn new(inputs: &[&Stage1Input], device: &Device) -> Self {
        let s = inputs.first().map_or(0, |i| i.size);
        let z0: Vec<f32> = inputs.iter().map(|i| i.reference_depth_m).collect();
        let n = inputs.len();
        let planes =
            |f: fn(&Stage1Input) -> &[f32]| inputs.iter().map(|i| f(i)).collect::<Vec<_>>();
        Self {
            depth_input: stack(&planes(|i| &i.depth_input), DEPTH_INPUT_CHANNELS, s, device),
            reference_depth_m: Tensor::from_data(TensorData::new(z0, [n, 1, 1, 1]), device),
            base_depth_m: stack(&planes(|i| &i.base_depth_m), 1, s, device),
            rays: stack(&planes(|i| &i.rays), 3, s, device),
            mask: stack(&planes(|i| &i.mask), 1, s, device),
        }
    }

    /// Metric depth `[batch, 1, s, s]` from `F_D`'s output, a correction of the base depth in
    /// [`DEPTH_SCALE_M`] units.
    pub fn depth_m(&self, correction: Tensor<4>) -> Tensor<4> {
        correction * DEPTH_SCALE_M + self.base_depth_m.clone()
    }

    /// `F_SN`'s input from a metric depth `[batch, 1, s, s]`: the back-projected points relative
    /// to the reference point, in [`DEPTH_SCALE_M`] units, and the mask.
    pub fn normal_input(&self, depth_m: Tensor<4>) -> Tensor<4> {
        // [batch, 3, 1, 1]: the point at z₀ on the patch's mean ray.
        let centre = self.rays.clone().mean_dim(2).mean_dim(3) * self.reference_depth_m.clone();
        let points = ((self.rays.clone() * depth_m - centre) / DEPTH_SCALE_M)
            .clamp(-INPUT_LIMIT, INPUT_LIMIT);
        Tensor::cat(vec![points, self.mask.clone()], 1)
    }
}

/// Depth completion and normal estimation, as a pair.
#[derive(Module, Debug)]
pub struct Stage1Model {
    /// `F_D`.
    pub depth: DepthNet,
    /// `F_SN`.
    pub normals: NormalNet,
}

/// What stage 1 says about one batch.
#[derive(Clone, Debug)]
pub struct Stage1Output {
    /// Completed depth, m: `[batch, 1, s, s]`.
    pub depth_m: Tensor<4>,
    /// Unit normals in the camera frame: `[batch, 3, s, s]`.
    pub normals: Tensor<4>,
}

impl Stage1Model {
    /// `Ŝ = F_SN(F_D(I, D))`.
    pub fn forward(&self, batch: &Stage1Batch) -> Stage1Output {
        let depth_m = batch.depth_m(self.depth.forward(batch.depth_input.clone()));
        let normals = self.normals.forward(batch.normal_input(depth_m.clone()));
        Stage1Output { depth_m, normals }
    }
}

/// The configurations of a [`Stage1Model`], saved beside its weights.
#[derive(Config, Debug)]
pub struct Stage1Config {
    /// `F_D`.
    pub depth: DepthNetConfig,
    /// `F_SN`.
    pub normals: NormalNetConfig,
    /// Patch side the networks were trained on, px.
    pub patch_size: usize,
}

impl Stage1Config {
    /// The shipped architecture, for patches of `patch_size`.
    pub fn standard(patch_size: usize) -> Self {
        Self::new(
            DepthNetConfig::new(DEPTH_INPUT_CHANNELS),
            NormalNetConfig::new(NORMAL_INPUT_CHANNELS),
            patch_size,
        )
    }

    /// Fresh networks.
    pub fn init(&self, device: &Device) -> Stage1Model {
        Stage1Model {
            depth: self.depth.init(device),
            normals: self.normals.init(device),
        }
    }
}

/// Where a network lives: `DIR/NAME.json` (its config) and `DIR/NAME.bpk` (its weights).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct WeightsPath {
    /// Folder.
    pub dir: PathBuf,
    /// File stem.
    pub name: String,
}

fn not_found(path: &Path) -> PerceptionError {
    PerceptionError::Io {
        path: path.to_owned(),
        source: std::io::Error::new(std::io::ErrorKind::NotFound, "no such file"),
    }
}

/// Renames `from` to `to`.
pub(crate) fn rename(from: &Path, to: &Path) -> Result<(), PerceptionError> {
    std::fs::rename(from, to).map_err(|source| PerceptionError::Io {
        path: to.to_owned(),
        source,
    })
}

/// Writes `model`'s parameters to `path` through a temporary file.
pub(crate) fn save_module<M: Module>(path: &Path, model: M) -> Result<(), PerceptionError> {
    let tmp = path.with_extension("partial");
    model.save_file(&tmp).map_err(|e| PerceptionError::Format {
        path: path.to_owned(),
        reason: e.to_string(),
    })?;
    rename(&tmp, path)
}

/// Reads the parameters at `path` into `fresh`, which must have the same structure.
pub(crate) fn load_module<M: Module>(path: &Path, fresh: M) -> Result<M, PerceptionError> {
    if !path.is_file() {
        return Err(not_found(path));
    }
    let record = burn::store::ModuleRecord::load(path).map_err(|e| PerceptionError::Format {
        path: path.to_owned(),
        reason: format!("not a weights file: {e}"),
    })?;
    fresh
        .try_load_record(record)
        .map_err(|e| PerceptionError::Format {
            path: path.to_owned(),
            reason: format!("does not fit its config: {e}"),
        })
}

impl WeightsPath {
    /// `dir/name.{json,bpk}`.
    pub fn new(dir: impl Into<PathBuf>, name: &str) -> Self {
        Self {
            dir: dir.into(),
            name: name.to_owned(),
        }
    }

    /// The config file.
    pub fn config(&self) -> PathBuf {
        self.dir.join(format!("{}.json", self.name))
    }

    /// The weights file.
    pub fn weights(&self) -> PathBuf {
        self.dir.join(format!("{}.bpk", self.name))
    }

    /// Whether both files exist.
    pub fn exists(&self) -> bool {
        self.config().is_file() && self.weights().is_file()
    }

    /// Writes `model` and `config`, each through a temporary file so that a crash never
    /// leaves a half-written file under the final name.
    pub fn save<C: Config, M: Module>(&self, config: &C, model: M) -> Result<(), PerceptionError> {
        std::fs::create_dir_all(&self.dir).map_err(|source| PerceptionError::Io {
            path: self.dir.clone(),
            source,
        })?;
        save_module(&self.weights(), model)?;
        self.save_config(config)
    }

    /// Writes `config` alone, through a temporary file, leaving the weights file as it is.
    pub fn save_config<C: Config>(&self, config: &C) -> Result<(), PerceptionError> {
        let cfg = self.config();
        let tmp = cfg.with_extension("partial");
        config.save(&tmp).map_err(|source| PerceptionError::Io {
            path: cfg.clone(),
            source,
        })?;
        rename(&tmp, &cfg)
    }

    /// Reads the config, builds the network with `init` and loads the weights into it. A
    /// missing file, a config that does not parse and weights that do not fit the config are
    /// errors naming the file.
    pub fn load<C: NetworkConfig, M: Module>(
        &self,
        init: impl FnOnce(&C) -> M,
    ) -> Result<(C, M), PerceptionError> {
        let cfg = self.config();
        if !cfg.is_file() {
            return Err(not_found(&cfg));
        }
        let config = C::load(&cfg).map_err(|e| PerceptionError::Format {
            path: cfg.clone(),
            reason: format!("not a config of this network: {e}"),
        })?;
        config.check().map_err(|reason| PerceptionError::Format {
            path: cfg.clone(),
            reason: format!("a network that cannot be built: {reason}"),
        })?;
        let model = load_module(&self.weights(), init(&config))?;
        Ok((config, model))
    }
}

/// A network's config as loaded from a weights folder: checked before the network is built,
/// so that a damaged file is an error naming it rather than a panic inside Burn.
pub trait NetworkConfig: Config {
    /// Why no network can be built from this config, if none can.
    fn check(&self) -> Result<(), String> {
        Ok(())
    }
}

impl NetworkConfig for Stage1Config {
    fn check(&self) -> Result<(), String> {
        self.depth.check()?;
        self.normals.check()?;
        if self.patch_size == 0 || self.patch_size > 1024 {
            return Err(format!("patch_size {}: out of range", self.patch_size));
        }
        Ok(())
    }
}

/// Stage 1 on one patch, for inference: completed depth (m) and unit normals, channel-major.
#[derive(Clone, Debug, PartialEq)]
pub struct PatchEstimate {
    /// Completed depth, m, 1 plane.
    pub depth_m: Vec<f32>,
    /// Unit normals in the camera frame, 3 planes.
    pub normals: Vec<f32>,
}

/// Reads a tensor back into a `Vec<f32>`.
pub fn to_vec<const D: usize>(t: Tensor<D>) -> Result<Vec<f32>, PerceptionError> {
    t.into_data()
        .try_to_vec::<f32>()
        .map_err(|e| PerceptionError::Invalid(format!("tensor readback: {e:?}")))
}

/// A stage-1 pair ready for inference, with the patch size it was trained on.
#[derive(Debug)]
pub struct Stage1 {
    /// The architecture and patch size.
    pub config: Stage1Config,
    /// The networks.
    pub model: Stage1Model,
}

impl Stage1 {
    /// Runs on a batch of patches and splits the result per patch. Patches of another size
    /// than the networks were trained on are an error.
    pub fn estimate(
        &self,
        inputs: &[&Stage1Input],
        device: &Device,
    ) -> Result<Vec<PatchEstimate>, PerceptionError> {
        let size = self.config.patch_size;
        if let Some(bad) = inputs.iter().find(|i| i.size != size) {
            return Err(PerceptionError::Invalid(format!(
                "patch of {0}×{0} px: these weights take {size}×{size}",
                bad.size
            )));
        }
        if inputs.is_empty() {
            return Ok(Vec::new());
        }
        let out = self.model.forward(&Stage1Batch::new(inputs, device));
        let depth = to_vec(out.depth_m)?;
        let normals = to_vec(out.normals)?;
        let plane = size * size;
        Ok(depth
            .chunks_exact(plane)
            .zip(normals.chunks_exact(3 * plane))
            .map(|(d, n)| PatchEstimate {
                depth_m: d.to_vec(),
                normals: n.to_vec(),
            })
            .collect())
    }
}

/// The consistency-trained pair in `dir` (`consistency.{json,bpk}`): stage 1 as shipped.
pub fn load_consistency(dir: &Path, device: &Device) -> Result<Stage1, PerceptionError> {
    let (config, model) =
        WeightsPath::new(dir, "consistency").load(|c: &Stage1Config| c.init(device))?;
    Ok(Stage1 { config, model })
}

/// The separately trained pair in `dir` (`depth.*` and `normals.*`), for the ablation.
/// The patch size is the one `depth` was trained on (its `depth.train.json`), or
/// [`crate::PATCH_SIZE`] for weights without a training record.
pub fn load_separate(dir: &Path, device: &Device) -> Result<Stage1, PerceptionError> {
    let (depth_config, depth) =
        WeightsPath::new(dir, "depth").load(|c: &DepthNetConfig| c.init(device))?;
    let (normals_config, normals) =
        WeightsPath::new(dir, "normals").load(|c: &NormalNetConfig| c.init(device))?;
    let record = dir.join("depth.train.json");
    let patch_size = match std::fs::read_to_string(&record) {
        Ok(text) => {
            let options: crate::TrainOptions =
                serde_json::from_str(&text).map_err(|e| PerceptionError::Format {
                    path: record.clone(),
                    reason: e.to_string(),
                })?;
            options.patch_size
        }
        Err(_) => crate::PATCH_SIZE,
    };
    Ok(Stage1 {
        config: Stage1Config::new(depth_config, normals_config, patch_size),
        model: Stage1Model { depth, normals },
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::patch::PatchBox;

    const K: [[f64; 3]; 3] = [[600.0, 0.0, 320.0], [0.0, 600.0, 240.0], [0.0, 0.0, 1.0]];

    /// An `s × s` patch: the object covers the left half, the sensor sees 0.8 m around it and
    /// nothing on it.
    fn patch(s: usize) -> Patch {
        let plane = s * s;
        let patch_box = PatchBox {
            u0: 300.0,
            v0: 220.0,
            side: 40.0,
        };
        let ray = patch_box.ray_planes(&K, s);
        let inside = |p: usize| p % s < s / 2;
        Patch {
            size: s,
            patch_box,
            object_id: 1,
            rgb: vec![0.5; 3 * plane],
            depth_raw: (0..plane)
                .map(|p| if inside(p) { 0.0 } else { 0.8 })
                .collect(),
            ray,
            mask: (0..plane).map(|p| f32::from(inside(p))).collect(),
            depth_gt: vec![0.75; plane],
            normal: vec![0.0; 3 * plane],
            silhouette: Default::default(),
        }
    }

    #[test]
    fn inputs_are_normalised_around_the_sensor_depth() -> Result<(), PerceptionError> {
        let s = 8;
        let input = Stage1Input::from_patch(&patch(s))?;
        assert_eq!(input.reference_depth_m, 0.8); // half the pixels are invalid: q0.2 of the rest
        let plane = s * s;
        // Right half: sensor depth at z₀ → 0, valid; left half: no return → 0, invalid.
        assert_eq!(input.depth_input[3 * plane + s - 1], 0.0);
        assert_eq!(input.depth_input[4 * plane + s - 1], 1.0);
        assert_eq!(input.depth_input[4 * plane], 0.0);
        assert_eq!(input.depth_input[5 * plane], 1.0);
        // K⁻¹p has z = 1.
        assert!(
            input.rays[2 * plane..]
                .iter()
                .all(|z| (z - 1.0).abs() < 1e-6)
        );
        // Mirroring twice is the identity; once, it negates the rays' x.
        assert_eq!(input.mirrored().mirrored(), input);
        assert_eq!(input.mirrored().rays[0], -input.rays[s - 1]);
        Ok(())
    }

    #[test]
    fn bad_patches_are_errors_not_nan() {
        let s = 8;
        let mut empty = patch(s);
        empty.mask.fill(0.0);
        assert!(
            matches!(Stage1Input::from_patch(&empty), Err(PerceptionError::Invalid(m)) if m.contains("empty mask"))
        );
        let mut blind = patch(s);
        blind.depth_raw.fill(0.0);
        assert!(
            matches!(Stage1Input::from_patch(&blind), Err(PerceptionError::Invalid(m)) if m.contains("no valid sensor depth"))
        );
        let mut nan = patch(s);
        nan.rgb[3] = f32::NAN;
        assert!(Stage1Input::from_patch(&nan).is_err());
    }

    #[test]
    fn stage1_runs_on_its_patch_size_only() -> Result<(), PerceptionError> {
        let device = Device::flex();
        let config = Stage1Config::standard(16);
        let stage1 = Stage1 {
            model: config.init(&device),
            config,
        };
        let input = Stage1Input::from_patch(&patch(16))?;
        let out = stage1.estimate(&[&input], &device)?;
        assert_eq!(out.len(), 1);
        assert!(out[0].depth_m.iter().all(|d| d.is_finite()));
        // Unit normals.
        let plane = 16 * 16;
        for p in 0..plane {
            let n = [0, 1, 2].map(|c| out[0].normals[c * plane + p]);
            let norm = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            assert!((norm - 1.0).abs() < 1e-3, "{norm}");
        }
        let wrong = Stage1Input::from_patch(&patch(8))?;
        assert!(
            matches!(stage1.estimate(&[&wrong], &device), Err(PerceptionError::Invalid(m)) if m.contains("8×8"))
        );
        Ok(())
    }

    #[test]
    fn weights_round_trip_and_bad_files_name_themselves() -> Result<(), PerceptionError> {
        let device = Device::flex();
        let dir = std::env::temp_dir().join(format!("clearbench-weights-{}", std::process::id()));
        let config = Stage1Config::standard(16);
        let model = config.init(&device);
        let input = Stage1Input::from_patch(&patch(16))?;
        let before = Stage1 {
            config: config.clone(),
            model: model.clone(),
        }
        .estimate(&[&input], &device)?;
        let path = WeightsPath::new(&dir, "consistency");
        path.save(&config, model)?;
        let loaded = load_consistency(&dir, &device)?;
        assert_eq!(loaded.estimate(&[&input], &device)?, before);
        // Corrupt weights, a missing file.
        std::fs::write(path.weights(), b"not burnpack").map_err(|source| PerceptionError::Io {
            path: path.weights(),
            source,
        })?;
        let err = load_consistency(&dir, &device)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(err.contains("consistency.bpk"), "{err}");
        let err = load_separate(&dir, &device)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(err.contains("depth.json"), "{err}");
        std::fs::remove_dir_all(&dir).ok();
        Ok(())
    }
}
