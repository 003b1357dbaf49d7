//! One module per subcommand.

mod fly;
mod tune;

use crate::args::{Cli, Command, CourseArgs};
use anyhow::{Context, Result};
use swoop_core::course::Course;
use swoop_core::vehicle::Vehicle;

pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Fly(args) => fly::run(args),
        Command::Tune(args) => tune::run(args),
    }
}

fn load(args: &CourseArgs) -> Result<(Course, Vehicle)> {
    let course = Course::load(&args.course)?;
    let vehicle = match &args.vehicle {
        Some(path) => Vehicle::from_file(path).with_context(|| format!("--vehicle {}", path.display()))?,
        None => Vehicle::fpv250(),
    };
    Ok((course, vehicle))
}
