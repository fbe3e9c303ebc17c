//! `clearbench demo`: scripted robot motions in the simulated world.

use std::path::PathBuf;

use clap::Subcommand;
use clearbench_tasks::{TaskError, default_fetch_urdf, demo_reach};

use crate::flags;

/// The demos.
#[derive(Subcommand)]
pub enum DemoCommand {
    /// Move the simulated gripper through the corners of a square with the IK controller.
    Reach {
        /// Side of the square, m.
        #[arg(long, default_value_t = 0.3)]
        #[arg(value_parser = flags::finite_positive, allow_negative_numbers = true)]
        side: f64,
        /// The robot's URDF (default: clearbench's Fetch).
        #[arg(long)]
        urdf: Option<PathBuf>,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
}

impl DemoCommand {
    /// Whether the demo reads the shipped assets: clearbench's Fetch, unless given a URDF.
    pub fn reads_shipped_assets(&self) -> bool {
        let Self::Reach { urdf, .. } = self;
        urdf.is_none()
    }
}

/// Runs the demo and prints how close the gripper came to each target.
pub fn run(command: DemoCommand) -> Result<(), TaskError> {
    let DemoCommand::Reach { side, urdf, json } = command;
    let results = demo_reach(&urdf.unwrap_or_else(default_fetch_urdf), side)?;
    if json {
        println!("{:#}", serde_json::json!(results));
        return Ok(());
    }
    for r in &results {
        println!(
            "target [{:.3} {:.3} {:.3}] m: simulated gripper within {:.2} mm after {:.2} s",
            r.target[0],
            r.target[1],
            r.target[2],
            r.error_m * 1e3,
            r.sim_secs
        );
    }
    Ok(())
}
