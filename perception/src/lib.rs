//! TransNet perception for clearbench: segmentation, depth completion and surface normals,
//! the generalized point cloud, the Pointformer and the pose and scale decoders.
//!
//! Not implemented yet: this crate is the place for the perception issues (TransNet stages 1
//! and 2). Like `clearbench-robot`, it never depends on the simulator.
