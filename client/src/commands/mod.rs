//! One module per subcommand.

mod bench;
mod compare;
#[cfg(feature = "demo")]
mod demo;
mod fleet;
mod fly;
mod library;
mod primitives;
mod train;
mod train_remote;
mod tune;

use crate::args::{Cli, ClosureArgs, Command, CourseArgs};
use anyhow::{Context, Result};
use swoop_core::course::Course;
use swoop_core::library::{Closure, Library};
use swoop_core::vehicle::Vehicle;

pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Fly(args) => fly::run(args),
        Command::Tune(args) => tune::run(args),
        Command::Train(args) => train::run(args),
        Command::Compare(args) => compare::run(args),
        Command::Library(args) => library::run(args),
        #[cfg(feature = "demo")]
        Command::Demo(args) => demo::run(args),
        Command::Bench(args) => bench::run(args),
        Command::Fleet(args) => fleet::run(args),
    }
}

fn load(args: &CourseArgs) -> Result<(Course, Vehicle)> {
    let course = Course::load(&args.course)?;
    Ok((course, load_vehicle(&args.vehicle)?))
}

fn load_vehicle(path: &Option<std::path::PathBuf>) -> Result<Vehicle> {
    match path {
        Some(path) => Vehicle::from_file(path).with_context(|| format!("--vehicle {}", path.display())),
        None => Ok(Vehicle::fpv250()),
    }
}

fn load_library(path: &std::path::Path) -> Result<Library> {
    Ok(Library::load(path)?)
}

fn closure(args: &ClosureArgs) -> Closure {
    Closure {
        epsilon_u_mps: args.epsilon_u,
        epsilon_lambda_m: args.epsilon_lambda,
        ..Closure::default()
    }
}
