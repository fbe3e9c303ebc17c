//! `clearbench render`: one RGB-D frame of a seeded scene from the Fetch's head camera.

use std::path::PathBuf;

use clearbench_sim::render::CameraSpec;
use clearbench_tasks::{RenderOptions, TaskError, default_fetch_urdf, render_scene, write_frame};

use super::{ProfileArg, SplitArg};
use crate::flags;

/// The arguments of `render`.
#[derive(clap::Args)]
pub struct Args {
    /// Seed of the scene, appearance, camera jitter and sensor noise.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Objects on the table (1–4).
    #[arg(long, default_value_t = 3)]
    objects: usize,
    /// Instances from this split.
    #[arg(long, value_enum, default_value = "test")]
    split: SplitArg,
    /// Depth sensor profile.
    #[arg(long, value_enum, default_value = "l515")]
    profile: ProfileArg,
    /// Image width, px.
    #[arg(long, default_value_t = 640)]
    width: u32,
    /// Image height, px.
    #[arg(long, default_value_t = 480)]
    height: u32,
    /// Focal length fx, px (default: the L515-like 601.3, scaled with the width).
    #[arg(long, value_parser = flags::finite_positive, allow_negative_numbers = true)]
    fx: Option<f64>,
    /// Focal length fy, px (default: scaled with the height).
    #[arg(long, value_parser = flags::finite_positive, allow_negative_numbers = true)]
    fy: Option<f64>,
    /// Output folder.
    #[arg(long, default_value = "out/render")]
    out: PathBuf,
}

/// Renders the frame, writes its images and prints what it holds.
pub fn run(args: Args) -> Result<(), TaskError> {
    let scaled = CameraSpec::default().with_resolution(args.width, args.height);
    let camera = CameraSpec {
        fx: args.fx.unwrap_or(scaled.fx),
        fy: args.fy.unwrap_or(scaled.fy),
        ..scaled
    };
    let profile = args.profile.into();
    let options = RenderOptions {
        urdf: default_fetch_urdf(),
        seed: args.seed,
        objects: args.objects,
        split: args.split.into(),
        profile,
        camera,
    };
    let frame = render_scene(&options)?;
    let files = write_frame(&frame, profile, args.seed, &args.out)?;
    let transparent = frame.transparent.iter().filter(|&&t| t).count();
    println!(
        "rendered {}×{} ({} transparent pixels, {} objects) into {}",
        args.width,
        args.height,
        transparent,
        frame.objects.len(),
        args.out.display()
    );
    for f in files {
        println!("  {}", f.display());
    }
    Ok(())
}
