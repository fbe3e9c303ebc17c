//! Learned instance segmentation: which pixels of an RGB-D image are glass, of which category,
//! and which object each belongs to. These are the masks the robot cuts its objects with; the
//! paper's pose tables use the ground-truth ones.
//!
//! A dense, bottom-up network in the manner of Panoptic-DeepLab, sized for the CPU:
//! - the image is averaged down by [`SEG_STRIDE`](crate::data::segmentation::SEG_STRIDE) (640×480 → 160×120 cells) into RGB, the
//!   sensor's depth and how much of it is valid ([`SEG_INPUT_CHANNELS`](crate::data::segmentation::SEG_INPUT_CHANNELS));
//! - a U-Net ([`SegNet`](crate::models::nets::SegNet)) predicts per cell the logits of background and the three categories,
//!   and the offset from the cell to its object's centre (the mean of its cells);
//! - connected foreground regions are objects, split where their cells' votes for centres
//!   gather at more than one clear peak (two glasses in front of each other). Each cell joins
//!   the peak nearest its vote, and an instance takes the category its cells' probabilities
//!   favour;
//! - a category head ([`crate::models::classifier`]) names each instance from its patch, and its
//!   confidence is the instance's score;
//! - masks come back at full resolution. A pixel is foreground where the bilinearly
//!   interpolated foreground probability exceeds ½, and belongs to the instance of the nearest
//!   foreground cell around it.
//!
//! [`Segmenter::segment`](segmenter::Segmenter::segment) returns the instances; [`predicted_image`](matching::predicted_image) swaps an image's
//! ground-truth masks and annotations for them, so that everything downstream (patches, both
//! stages) runs on predicted masks unchanged.

pub mod decode;
pub mod masks;
pub mod matching;
pub mod segmenter;
