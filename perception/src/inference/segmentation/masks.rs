//! What the segmentation finds in one image: an instance id per pixel and each instance's
//! category, score and box.

/// One predicted object.
#[derive(Clone, Debug, PartialEq)]
pub struct InstanceMask {
    /// Its id in [`Segmentation::instance`], from 1.
    pub id: u8,
    /// Category index in [`crate::data::dataset::CATEGORY_NAMES`].
    pub category: usize,
    /// Confidence in (0, 1]: the mean probability of its category over its cells.
    pub score: f32,
    /// Full-resolution pixels.
    pub pixels: u32,
    /// Bounding box `[x_min, y_min, x_max, y_max]`, px, inclusive.
    pub bbox: [u32; 4],
}

/// The segmentation of one image.
#[derive(Clone, Debug, PartialEq)]
pub struct Segmentation {
    /// Image width, px.
    pub width: usize,
    /// Instance id per full-resolution pixel, 0 for background.
    pub instance: Vec<u8>,
    /// The instances, by id.
    pub instances: Vec<InstanceMask>,
}
