//! The compute device every network trains and runs on.

use burn::tensor::Device;

/// The device stage 1 trains and runs on: the first enabled backend, GPUs before the CPU (see
/// the crate's `cuda` and `wgpu` features), unless the `BURN_DEVICE` variable names one. On a
/// default build that is Burn's pure-Rust `flex` CPU backend.
pub fn compute_device() -> Device {
    Device::default()
}
