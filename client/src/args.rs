//! Command-line arguments, validated at the edge: a value that parses here is
//! one the core accepts.

use clap::{Args, Parser, Subcommand, ValueEnum};
use std::path::PathBuf;

#[derive(Debug, Parser)]
#[command(
    name = "swoop",
    version,
    about = "Swift quadcopter maneuvers: fly courses, learn primitives, use a swoop server"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
    /// API key sent to a swoop server on every remote command.
    #[arg(long, global = true, env = "SWOOP_API_KEY", hide_env_values = true)]
    pub api_key: Option<String>,
    /// CA certificate (PEM) to trust for an https:// server (default: the system's roots).
    #[arg(long, global = true, env = "SWOOP_CA_FILE")]
    pub ca_file: Option<PathBuf>,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Fly a course end to end and report what was measured.
    Fly(FlyArgs),
    /// Find the baseline's limit speed scale on a course by search.
    Tune(TuneArgs),
    /// Learn motion primitives for a course's turns or the standard catalog.
    Train(TrainArgs),
    /// Fly baseline and agent on the same nominal path and speed scale.
    Compare(CompareArgs),
    /// Inspect and move a swoop server's library: stats, ls, show, export, import.
    Library(LibraryArgs),
    /// Start a server in-process, train a course's turns on it over gRPC (default: the maze), and compare.
    #[cfg(feature = "demo")]
    Demo(DemoArgs),
    /// Load a swoop server and measure it: `bench lookup`.
    Bench(BenchArgs),
    /// Fly many vehicles at once against a server, in real time, and report.
    Fleet(FleetArgs),
}

/// Help text of `--server` where a local `--library FILE` is the alternative.
const SERVER_HELP: &str = "A swoop server's gRPC URL (e.g. http://127.0.0.1:50051) to use instead of a \
    local --library file; without either, the env SWOOP_SERVER";

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Controller {
    /// The geometric tracking controller over the minimum-snap trajectory.
    Baseline,
    /// The baseline plus learned primitives at the turns the library is confident about.
    Agent,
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
    /// Draw the flight (top and side view, deviation, turn times) as an SVG in DIR.
    #[arg(long, value_name = "DIR")]
    pub plot: Option<PathBuf>,
    /// Print one JSON object instead of a summary.
    #[arg(long)]
    pub json: bool,
    /// The library of learned primitives (`--controller agent` needs it or --server).
    #[arg(long, conflicts_with = "server")]
    pub library: Option<PathBuf>,
    #[arg(long, value_name = "URL", help = SERVER_HELP)]
    pub server: Option<String>,
    #[command(flatten)]
    pub closure: ClosureArgs,
    #[command(flatten)]
    pub agent: AgentArgs,
}

/// How the agent flies its primitives.
#[derive(Debug, Args)]
pub struct AgentArgs {
    /// `on`: correct each primitive toward the path it flies from the real
    /// entry on the nominal airframe (bounded thrust and tilt), as the
    /// training does by default; `off`: the paper's open-loop profile (for a
    /// library trained with `train --primitive-feedback off`).
    #[arg(long, value_enum, default_value = "on")]
    pub primitive_feedback: Switch,
}

impl AgentArgs {
    pub fn config(&self) -> swoop_core::agent::AgentConfig {
        swoop_core::agent::AgentConfig {
            primitive_feedback: self.primitive_feedback == Switch::On,
            ..swoop_core::agent::AgentConfig::default()
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Switch {
    Off,
    On,
}

/// ε of the confidence switch (eq 17).
#[derive(Debug, Args)]
pub struct ClosureArgs {
    /// ε_u: largest entry-speed difference to a stored state (m/s).
    #[arg(long, default_value_t = 0.3, value_parser = parse_non_negative)]
    pub epsilon_u: f64,
    /// ε_λ: largest mean distance between shape curves (m).
    #[arg(long, default_value_t = 0.05, value_parser = parse_non_negative)]
    pub epsilon_lambda: f64,
}

#[derive(Debug, Args)]
#[group(required = true, multiple = false, id = "training_set")]
pub struct TrainingSet {
    /// Learn the turns of this course (built-in name or file).
    #[arg(long)]
    pub course: Option<String>,
    /// Learn a catalog of synthetic turns: `standard` (72 maneuvers).
    #[arg(long, value_enum)]
    pub catalog: Option<Catalog>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Catalog {
    Standard,
}

#[derive(Debug, Args)]
#[command(
    after_help = "With --server the job runs on the server and this command watches it; \
    Ctrl-C stops watching but does not cancel the job."
)]
pub struct TrainArgs {
    #[command(flatten)]
    pub set: TrainingSet,
    /// Where to write the library (JSON, the format in the README). With
    /// --server: optional, the server's whole library is exported there at the end.
    #[arg(long)]
    pub library: Option<PathBuf>,
    /// Train on this swoop server (gRPC URL) instead of here; default: the env
    /// SWOOP_SERVER when no --library is given. Ctrl-C stops watching, the job goes on.
    #[arg(long, value_name = "URL")]
    pub server: Option<String>,
    /// Episodes per maneuver (paper V-A: 200).
    #[arg(long, default_value_t = 200, value_parser = clap::value_parser!(u32).range(1..=100_000))]
    pub iterations: u32,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// With --course: training passes. Each pass after the first flies the
    /// agent with the library so far and learns the turn entries it meets.
    // 5 by default: racing 11.3 % instead of 9.8 % at 3, the maze the same.
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u32).range(1..=20))]
    pub passes: u32,
    /// Worker threads (default: all cores). Local training only.
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=256))]
    pub threads: Option<u32>,
    /// Airframe file (default: the FPV250). Local training only.
    #[arg(long)]
    pub vehicle: Option<PathBuf>,
    /// How the training episodes (and the passes' agent) fly primitives:
    /// `on` (the default) with feedback, as `fly --primitive-feedback on`
    /// will, `off` open loop, as the paper. Local training only.
    #[arg(long, value_enum)]
    pub primitive_feedback: Option<Switch>,
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct CompareArgs {
    #[command(flatten)]
    pub course: CourseArgs,
    /// The agent's library file (or --server).
    #[arg(long, conflicts_with = "server")]
    pub library: Option<PathBuf>,
    #[arg(long, value_name = "URL", help = SERVER_HELP)]
    pub server: Option<String>,
    /// Speed scale (default: the baseline's limit stored in the course).
    #[arg(long, value_parser = parse_speed_scale, allow_hyphen_values = true)]
    pub speed_scale: Option<f64>,
    /// Also fly disturbance seeds 1..=K with each controller.
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u64).range(0..=1000))]
    pub seeds: u64,
    /// Draw the nominal flights of both controllers (Figs 4-5) as an SVG in DIR.
    #[arg(long, value_name = "DIR")]
    pub plot: Option<PathBuf>,
    #[command(flatten)]
    pub closure: ClosureArgs,
    #[command(flatten)]
    pub agent: AgentArgs,
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct LibraryArgs {
    #[command(subcommand)]
    pub command: LibraryCommand,
    /// The swoop server's gRPC URL.
    #[arg(long, global = true, value_name = "URL", env = "SWOOP_SERVER", default_value = crate::remote::DEFAULT_SERVER)]
    pub server: String,
    /// Print one JSON object instead of text.
    #[arg(long, global = true)]
    pub json: bool,
}

#[derive(Debug, Subcommand)]
pub enum LibraryCommand {
    /// Counts and ranges of the stored maneuvers.
    Stats,
    /// List stored maneuvers, filtered by their state's descriptors.
    Ls(ListArgs),
    /// One maneuver with its state and every primitive explored for it.
    Show {
        /// The maneuver's id (as `ls` shows it).
        id: i64,
    },
    /// Draw a maneuver's explored roll, pitch and yaw-rate profiles (Fig. 3) as an SVG.
    Plot {
        /// The maneuver's id (as `ls` shows it).
        #[arg(long, value_name = "ID")]
        maneuver: i64,
        /// The SVG file to write.
        #[arg(long, value_name = "FILE")]
        out: PathBuf,
    },
    /// Write the whole library to FILE (the portable swoop-library JSON).
    Export { file: PathBuf },
    /// Add the maneuvers of a library FILE to the server's library.
    Import {
        file: PathBuf,
        /// Delete every stored maneuver first.
        #[arg(long)]
        replace: bool,
    },
    /// Write a synthetic library FILE (no server needed): many states around the
    /// catalog's and the courses' turns, random actions and Q. For measuring.
    Synth(SynthArgs),
}

#[derive(Debug, Args)]
pub struct SynthArgs {
    /// How many maneuvers.
    #[arg(long, value_name = "N")]
    pub maneuvers: usize,
    /// The library file to write.
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// clustered: thousands of states within a few ε of each of 32 turns;
    /// catalog: loosely around every turn; uniform: evenly over the state bounds.
    #[arg(long, default_value = "clustered", value_parser = parse_distribution)]
    pub distribution: swoop_core::synth::Distribution,
    /// Actions per maneuver (1-10); default: 1 to 10, mean about 2.5.
    #[arg(long, value_name = "K", value_parser = clap::value_parser!(u8).range(1..=10))]
    pub actions_per_maneuver: Option<u8>,
    /// Airframe for the turn families (TOML); default: the 250 mm FPV quad.
    #[arg(long, value_name = "FILE")]
    pub vehicle: Option<PathBuf>,
}

fn parse_distribution(s: &str) -> Result<swoop_core::synth::Distribution, String> {
    swoop_core::synth::Distribution::parse(s)
}

#[derive(Debug, Args)]
pub struct ListArgs {
    /// Entry speed at least this (m/s).
    #[arg(long, value_name = "M/S", value_parser = parse_finite, allow_hyphen_values = true)]
    pub min_speed: Option<f64>,
    /// Entry speed at most this (m/s).
    #[arg(long, value_name = "M/S", value_parser = parse_finite, allow_hyphen_values = true)]
    pub max_speed: Option<f64>,
    /// Turn angle at least this (degrees).
    #[arg(long, value_name = "DEG", value_parser = parse_finite, allow_hyphen_values = true)]
    pub min_angle: Option<f64>,
    /// Turn angle at most this (degrees).
    #[arg(long, value_name = "DEG", value_parser = parse_finite, allow_hyphen_values = true)]
    pub max_angle: Option<f64>,
    /// Altitude change through the turn at least this (m, negative: a dive).
    #[arg(long, value_name = "M", value_parser = parse_finite, allow_hyphen_values = true)]
    pub min_climb: Option<f64>,
    /// Altitude change through the turn at most this (m).
    #[arg(long, value_name = "M", value_parser = parse_finite, allow_hyphen_values = true)]
    pub max_climb: Option<f64>,
    /// Only maneuvers learned by this training job.
    #[arg(long, value_name = "ID")]
    pub job: Option<i64>,
    /// Show at most this many maneuvers (0: all, paging through the server's list).
    #[arg(long, default_value_t = 100)]
    pub limit: usize,
}

#[cfg(feature = "demo")]
#[derive(Debug, Args)]
pub struct DemoArgs {
    /// The built-in course whose turns the demo trains and flies.
    #[arg(long, default_value = "maze")]
    pub course: String,
    /// Episodes per maneuver of the training job.
    #[arg(long, default_value_t = 200, value_parser = clap::value_parser!(u32).range(1..=100_000))]
    pub iterations: u32,
    /// Training passes of the job.
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u32).range(1..=20))]
    pub passes: u32,
    /// Seed of the training job.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Also fly disturbance seeds 1..=K with each controller.
    #[arg(long, value_name = "K", default_value_t = 0, value_parser = clap::value_parser!(u64).range(0..=1000))]
    pub seeds: u64,
    #[command(flatten)]
    pub closure: ClosureArgs,
    /// Where the demo draws its two flights (an SVG; the directory is created).
    #[arg(long, value_name = "DIR", default_value = "swoop-plots")]
    pub plot: PathBuf,
    /// Print the comparison as JSON, with the server's addresses and the job.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct BenchArgs {
    #[command(subcommand)]
    pub command: BenchCommand,
}

#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// Load the server's gRPC Lookup: open loop at a fixed rate, closed loop
    /// at a concurrency, or one vehicle's sequential lookups; report latency
    /// percentiles, achieved rate and errors by kind.
    Lookup(BenchLookupArgs),
}

#[derive(Debug, Args)]
#[command(
    group(clap::ArgGroup::new("load").required(true).multiple(false).args(["rate", "concurrency", "sequential"])),
    after_help = "Exactly one load: --rate R --duration S (open loop; latency counts from each request's \
    intended send time, so a server falling behind shows as latency, not as a lower rate), \
    --concurrency C --requests N (closed loop: saturation throughput), or --sequential N (one vehicle)."
)]
pub struct BenchLookupArgs {
    /// The swoop server's gRPC URL.
    #[arg(long, value_name = "URL", env = "SWOOP_SERVER", default_value = crate::remote::DEFAULT_SERVER)]
    pub server: String,
    /// Open loop: lookups per second, sent at evenly spaced intended times.
    #[arg(long, value_name = "PER_S", requires = "duration", value_parser = parse_positive, allow_hyphen_values = true)]
    pub rate: Option<f64>,
    /// Open loop: how long to send for (s).
    #[arg(long, value_name = "S", requires = "rate", value_parser = parse_positive, allow_hyphen_values = true)]
    pub duration: Option<f64>,
    /// Closed loop: workers, each sending its next lookup when the last is answered.
    #[arg(long, value_name = "C", requires = "requests", value_parser = clap::value_parser!(u32).range(1..=100_000))]
    pub concurrency: Option<u32>,
    /// Closed loop: lookups in all.
    #[arg(long, value_name = "N", requires = "concurrency", value_parser = clap::value_parser!(u64).range(1..))]
    pub requests: Option<u64>,
    /// One vehicle: N lookups one after another over one connection.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    pub sequential: Option<u64>,
    /// HTTP/2 connections the requests are spread over, round-robin (open and closed loop).
    #[arg(long, value_name = "N", default_value_t = 4, conflicts_with = "sequential",
          value_parser = clap::value_parser!(u32).range(1..=1024))]
    pub connections: u32,
    /// Open loop: lookups outstanding at most; a send time that finds this many
    /// waiting counts as a `client_backlog` error instead of being delayed.
    #[arg(long, value_name = "N", default_value_t = 10_000, requires = "rate",
          value_parser = clap::value_parser!(u64).range(1..=1_000_000))]
    pub max_in_flight: u64,
    /// Each lookup's gRPC deadline (ms); a later answer is a `deadline_exceeded` error.
    #[arg(long, value_name = "MS", default_value_t = 1000, value_parser = clap::value_parser!(u64).range(1..=3_600_000))]
    pub deadline_ms: u64,
    /// Look up the states of this library file's maneuvers, cycling through them
    /// (default: synthetic states, see --distribution).
    #[arg(long, value_name = "FILE")]
    pub states: Option<PathBuf>,
    /// Cycle through the states in a seeded random order instead of in order.
    #[arg(long)]
    pub shuffle: bool,
    /// Synthetic states (without --states): clustered, catalog or uniform, drawn
    /// as `library synth` draws them (same seed and distribution: the same states).
    #[arg(long, default_value = "clustered", value_parser = parse_distribution, conflicts_with = "states")]
    pub distribution: swoop_core::synth::Distribution,
    /// Seed of the synthetic states and of --shuffle.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Next-best choices to ask for with each lookup (0-8).
    #[arg(long, value_name = "K", default_value_t = 0, value_parser = clap::value_parser!(u32).range(0..=8))]
    pub alternatives: u32,
    /// Move each state by up to R times the default closure's ε (speed and
    /// inner shape points, seeded by --seed), as vehicles meeting a stored
    /// turn ask; 0 looks up the states as they are.
    #[arg(long, value_name = "R", default_value_t = 0.0, value_parser = parse_reach)]
    pub reach_eps: f64,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

/// A reach in ε: finite, 0 to 1,000.
fn parse_reach(text: &str) -> Result<f64, String> {
    let v: f64 = text.trim().parse().map_err(|_| format!("`{text}` is not a number"))?;
    if v.is_finite() && (0.0..=1000.0).contains(&v) {
        Ok(v)
    } else {
        Err(format!("must be a number from 0 to 1000, got {text}"))
    }
}

/// A positive finite number.
pub fn parse_positive(text: &str) -> Result<f64, String> {
    let v: f64 = text.trim().parse().map_err(|_| format!("`{text}` is not a number"))?;
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(format!("must be a positive number, got {text}"))
    }
}

/// A finite number (negative allowed).
pub fn parse_finite(text: &str) -> Result<f64, String> {
    let v: f64 = text.trim().parse().map_err(|_| format!("`{text}` is not a number"))?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(format!("must be a finite number, got {text}"))
    }
}

/// A non-negative finite number.
pub fn parse_non_negative(text: &str) -> Result<f64, String> {
    let v: f64 = text.trim().parse().map_err(|_| format!("`{text}` is not a number"))?;
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(format!("must be a non-negative number, got {text}"))
    }
}

#[derive(Debug, Args)]
pub struct FleetArgs {
    #[command(flatten)]
    pub course: CourseArgs,
    /// How many vehicles fly at once (each its own thread and connection).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=1000))]
    pub vehicles: u32,
    /// The swoop server's gRPC URL.
    #[arg(long, value_name = "URL", env = "SWOOP_SERVER")]
    pub server: String,
    /// Flights each vehicle flies, one after the other.
    #[arg(long, value_name = "K", default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=10_000))]
    pub flights_per_vehicle: u32,
    /// Simulated seconds per wall-clock second (1 = real time).
    #[arg(long, value_name = "X", default_value_t = 1.0, value_parser = parse_time_scale)]
    pub time_scale: f64,
    /// Seed of the vehicles' disturbances (every flight draws its own).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Report each primitive-flown turn's outcome to the server (fleet learning).
    #[arg(long)]
    pub report_outcomes: bool,
    /// A lookup not answered within this (wall ms) leaves the turn to the baseline.
    #[arg(long, value_name = "MS", default_value_t = 10.0, value_parser = parse_positive, allow_negative_numbers = true)]
    pub lookup_deadline_ms: f64,
    /// How long before a turn's entry (simulated s) its decision is started.
    #[arg(long, value_name = "S", default_value_t = 0.5, value_parser = parse_positive)]
    pub lead_s: f64,
    /// A primitive decided ahead is flown only if the vehicle enters within
    /// this distance (m) of the predicted entry its rollout started from.
    #[arg(long, value_name = "M", default_value_t = 0.05, value_parser = parse_positive)]
    pub entry_tolerance_m: f64,
    /// … and within this speed difference (m/s).
    #[arg(long, value_name = "MPS", default_value_t = 0.1, value_parser = parse_positive)]
    pub entry_tolerance_mps: f64,
    /// Threads preparing the fleet's turn decisions (default: the machine's cores).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=256))]
    pub workers: Option<u32>,
    /// Speed scale (default: the baseline's limit stored in the course).
    #[arg(long, value_parser = parse_speed_scale, allow_hyphen_values = true)]
    pub speed_scale: Option<f64>,
    #[command(flatten)]
    pub closure: ClosureArgs,
    #[command(flatten)]
    pub agent: AgentArgs,
    /// Draw per-vehicle navigation times and the lookup latencies as an SVG in DIR.
    #[arg(long, value_name = "DIR")]
    pub plot: Option<std::path::PathBuf>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

/// A time scale: positive, at most 1000 (faster than any machine can fly a fleet).
pub fn parse_time_scale(text: &str) -> Result<f64, String> {
    let v = parse_positive(text)?;
    if v <= 1000.0 {
        Ok(v)
    } else {
        Err(format!("must be at most 1000, got {text}"))
    }
}

#[derive(Debug, Args)]
pub struct TuneArgs {
    #[command(flatten)]
    pub course: CourseArgs,
    /// Store the found scale in the course file (a path, or `courses/<name>.toml` here).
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
