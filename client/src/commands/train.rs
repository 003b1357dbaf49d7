//! `swoop train`: learn primitives for a training set and write the library
//! — here, or as a job on a swoop server (`train_remote`).

use super::load_vehicle;
use crate::args::{Catalog, TrainArgs};
use crate::output::{emit, emit_json};
use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde::Serialize;
use swoop_core::course::Course;
use swoop_core::dynamics::Quadrotor;
use swoop_core::learning::{standard_catalog, train_all, train_course, LearningConfig};
use swoop_core::library::Closure;
use swoop_core::mission::{Mission, MissionConfig};

#[derive(Serialize)]
struct TrainSummary {
    training_set: String,
    library: String,
    maneuvers: usize,
    episodes: u64,
    primitives: usize,
    positive_q_maneuvers: usize,
    iterations: u32,
    seed: u64,
    threads: usize,
    /// Whether the episodes flew primitives with feedback (the library must
    /// be flown the same way).
    primitive_feedback: bool,
    wall_time_s: f64,
}

pub fn run(args: TrainArgs) -> Result<()> {
    if let Some(url) = crate::remote::server_or_env(&args.server, args.library.is_some()) {
        return super::train_remote::run(&args, &url);
    }
    let Some(library_path) = args.library.clone() else {
        anyhow::bail!("train needs --library FILE (to train here) or --server URL (to train on a server)");
    };
    let vehicle = load_vehicle(&args.vehicle)?;
    let (name, set, mission) = match (&args.set.course, args.set.catalog) {
        (Some(course), _) => {
            let course = Course::load(course)?;
            let scale = Mission::default_speed_scale(&course);
            let mission = Mission::plan(&course, &vehicle, scale, &MissionConfig::default())?;
            let name = format!("turns of {} at speed scale {scale}", course.name);
            (name, Vec::new(), Some(mission))
        }
        (None, Some(Catalog::Standard)) => ("standard catalog".to_string(), standard_catalog(&vehicle)?, None),
        (None, None) => unreachable!("clap requires --course or --catalog"),
    };
    // Fail on an unwritable path before spending the training time.
    std::fs::write(&library_path, b"").with_context(|| format!("cannot write library {}", library_path.display()))?;
    let threads = args.threads.map_or_else(
        || std::thread::available_parallelism().map_or(1, |n| n.get()),
        |t| t as usize,
    );
    let mut config = LearningConfig {
        iterations: args.iterations as usize,
        ..LearningConfig::default()
    };
    if let Some(feedback) = args.primitive_feedback {
        config.episode.primitive_feedback = feedback == crate::args::Switch::On;
    }
    let bar = ProgressBar::new(mission.as_ref().map_or(set.len(), |m| m.turns.len()) as u64);
    bar.set_draw_target(ProgressDrawTarget::stderr());
    bar.set_style(
        ProgressStyle::with_template("training {bar:40} {pos}/{len} maneuvers {elapsed_precise}")
            .expect("a valid template"),
    );
    let started = std::time::Instant::now();
    let on_progress = |done: usize| bar.set_position(done as u64);
    let library = match &mission {
        Some(mission) => {
            let closure = Closure::default();
            train_course(
                mission,
                &config,
                args.seed,
                threads,
                args.passes as usize,
                &closure,
                &|done| {
                    bar.set_length(bar.length().unwrap_or(0).max(done as u64));
                    on_progress(done)
                },
            )
        }
        None => train_all(
            &Quadrotor::new(vehicle),
            &set,
            &config,
            args.seed,
            threads,
            &on_progress,
        ),
    };
    bar.finish_and_clear();
    let wall_time_s = started.elapsed().as_secs_f64();
    library.save(&library_path)?;
    let summary = TrainSummary {
        training_set: name,
        library: library_path.display().to_string(),
        maneuvers: library.maneuvers.len(),
        episodes: library.maneuvers.iter().map(|m| m.episodes()).sum(),
        primitives: library.primitive_count(),
        positive_q_maneuvers: library
            .maneuvers
            .iter()
            .filter(|m| m.actions.iter().any(|a| a.q > 0.0))
            .count(),
        iterations: args.iterations,
        seed: args.seed,
        threads,
        primitive_feedback: config.episode.primitive_feedback,
        wall_time_s,
    };
    if args.json {
        emit_json(&summary)
    } else {
        emit(&format!(
            "trained {} ({} maneuvers, {} episodes, {} with a positive-Q primitive, primitives flown {}) in {:.2} s on {} threads; wrote {}\n",
            summary.training_set,
            summary.maneuvers,
            summary.episodes,
            summary.positive_q_maneuvers,
            if summary.primitive_feedback { "with feedback" } else { "open loop" },
            wall_time_s,
            threads,
            summary.library
        ))
        .map_err(Into::into)
    }
}
