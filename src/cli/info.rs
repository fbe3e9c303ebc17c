//! The commands that describe what clearbench is made of: `urdf`, `objects` and `simulate`.

use std::path::PathBuf;

use clearbench_tasks::{
    SimulateOptions, TaskError, default_fetch_urdf, export_meshes, objects_table,
    parse_joint_values, simulate as simulate_scene, urdf_report,
};

use super::SplitArg;
use crate::flags;

/// The arguments of `urdf`.
#[derive(clap::Args)]
pub struct UrdfArgs {
    /// The URDF file.
    file: PathBuf,
    /// A directory to search for `package://` URIs (repeatable; ROS_PACKAGE_PATH is
    /// searched after these).
    #[arg(long = "package-path", value_name = "DIR")]
    package_path: Vec<PathBuf>,
    /// A joint value, NAME=RAD (or metres for prismatic joints); repeatable. Joints not
    /// named are at 0.
    #[arg(long = "q", value_name = "NAME=RAD", allow_hyphen_values = true)]
    q: Vec<String>,
    /// Report only this link.
    #[arg(long)]
    link: Option<String>,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
}

/// Prints the URDF's tree and link poses, its warnings on stderr.
pub fn urdf(args: UrdfArgs) -> Result<(), TaskError> {
    let values = parse_joint_values(&args.q)?;
    let report = urdf_report(
        &args.file,
        &args.package_path,
        &values,
        args.link.as_deref(),
    )?;
    for warning in &report.warnings {
        eprintln!("warning: {warning}");
    }
    if args.json {
        println!("{:#}", report.json);
    } else {
        print!("{}", report.text);
    }
    Ok(())
}

/// The arguments of `objects`.
#[derive(clap::Args)]
pub struct ObjectsArgs {
    /// Also write every instance's mesh as OBJ into this directory.
    #[arg(long, value_name = "DIR")]
    export: Option<PathBuf>,
}

/// Prints the object library, and exports its meshes where asked.
pub fn objects(args: ObjectsArgs) -> Result<(), TaskError> {
    print!("{}", objects_table());
    if let Some(dir) = args.export {
        let n = export_meshes(&dir)?;
        println!("\nwrote {n} meshes to {}", dir.display());
    }
    Ok(())
}

/// The arguments of `simulate`.
#[derive(clap::Args)]
pub struct SimulateArgs {
    /// Simulated seconds.
    #[arg(long, default_value_t = 5.0)]
    #[arg(value_parser = flags::finite_non_negative, allow_negative_numbers = true)]
    seconds: f64,
    /// Seed for the choice and placement of objects.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Objects on the table (0–3).
    #[arg(long, default_value_t = 3)]
    objects: usize,
    /// Instances from this split.
    #[arg(long, value_enum, default_value = "test")]
    split: SplitArg,
    /// The robot's URDF (default: clearbench's Fetch).
    #[arg(long)]
    urdf: Option<PathBuf>,
    /// A directory to search for `package://` URIs (repeatable).
    #[arg(long = "package-path", value_name = "DIR")]
    package_path: Vec<PathBuf>,
    /// A start joint value, NAME=RAD; repeatable (default: the Fetch's tucked arm).
    #[arg(long = "q", value_name = "NAME=RAD", allow_hyphen_values = true)]
    q: Vec<String>,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
}

impl SimulateArgs {
    /// Whether the run reads the shipped assets: clearbench's Fetch, unless given a URDF.
    pub fn reads_shipped_assets(&self) -> bool {
        self.urdf.is_none()
    }
}

/// Steps the scene and prints its timing and where the objects ended.
pub fn simulate(args: SimulateArgs) -> Result<(), TaskError> {
    let options = SimulateOptions {
        urdf: args.urdf.unwrap_or_else(default_fetch_urdf),
        package_dirs: args.package_path,
        joint_values: parse_joint_values(&args.q)?,
        seconds: args.seconds,
        seed: args.seed,
        objects: args.objects,
        split: args.split.into(),
    };
    let report = simulate_scene(&options)?;
    for warning in &report.warnings {
        eprintln!("warning: {warning}");
    }
    if args.json {
        println!("{:#}", serde_json::json!(report));
        return Ok(());
    }
    println!(
        "{} steps ({:.2} s simulated) in {:.2} s wall: {:.1} µs per step, {:.1}× real time",
        report.steps,
        report.sim_secs,
        report.wall_secs,
        report.step_micros,
        report.sim_secs / report.wall_secs.max(1e-9)
    );
    for (name, p, tilt) in &report.objects {
        println!(
            "  {name:<14} at [{:.3} {:.3} {:.3}] m, tilt {tilt:.1}°",
            p[0], p[1], p[2]
        );
    }
    Ok(())
}
