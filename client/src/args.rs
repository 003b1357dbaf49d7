//! Command-line arguments, validated at the edge: a value that parses here is
//! one the core accepts.

use clap::{Args, Parser, Subcommand, ValueEnum};
use std::path::PathBuf;

#[derive(Debug, Parser)]
#[command(
    name = "swoop",
    version,
    about = "Swift quadcopter maneuvers: fly courses, find the baseline's limit"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Fly a course end to end and report what was measured.
    Fly(FlyArgs),
    /// Find the baseline's limit speed scale on a course by search.
    Tune(TuneArgs),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Controller {
    /// The geometric tracking controller over the minimum-snap trajectory.
    Baseline,
}

#[derive(Debug, Args)]
pub struct CourseArgs {
    /// A built-in course (maze, racing, lab) or a path to a course .toml file.
    #[arg(long)]
    pub course: String,
    /// Airframe file (default: the FPV250 of paper Table I).
    #[arg(long)]
    pub vehicle: Option<PathBuf>,
}

#[derive(Debug, Args)]
pub struct FlyArgs {
    #[command(flatten)]
    pub course: CourseArgs,
    #[arg(long, value_enum, default_value = "baseline")]
    pub controller: Controller,
    /// Speed scale of the trajectory (default: the limit stored in the course, else 1).
    #[arg(long, value_parser = parse_speed_scale, allow_hyphen_values = true)]
    pub speed_scale: Option<f64>,
    /// Fly with seeded disturbances (mass, gusts, sensor noise, initial jitter).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Write one CSV row per physics step to this file.
    #[arg(long)]
    pub trace: Option<PathBuf>,
    /// Print one JSON object instead of a summary.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct TuneArgs {
    #[command(flatten)]
    pub course: CourseArgs,
    /// Store the found scale in the course file (a path, or courses/<name>.toml here).
    #[arg(long)]
    pub write: bool,
    #[arg(long)]
    pub json: bool,
}

/// A speed scale: finite and positive.
pub fn parse_speed_scale(text: &str) -> Result<f64, String> {
    let v: f64 = text.trim().parse().map_err(|_| format!("`{text}` is not a number"))?;
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(format!("must be a positive number, got {text}"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn speed_scale_must_be_positive_and_finite() {
        assert_eq!(parse_speed_scale("1.5"), Ok(1.5));
        assert!(parse_speed_scale("-1").is_err());
        assert!(parse_speed_scale("0").is_err());
        assert!(parse_speed_scale("nan").is_err());
        assert!(parse_speed_scale("inf").is_err());
        assert!(parse_speed_scale("abc").unwrap_err().contains("not a number"));
    }
}
