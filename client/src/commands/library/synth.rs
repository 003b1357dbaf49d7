//! `swoop library synth`: a synthetic library file of any size, written one
//! maneuver at a time (memory does not grow with N), for measuring the
//! server and its index.

use crate::args::SynthArgs;
use crate::commands::load_vehicle;
use crate::output::{emit, emit_json};
use anyhow::{Context, Result};
use serde::Serialize;
use std::io::BufWriter;
use swoop_core::library::{Closure, LibraryWriter};
use swoop_core::synth::{turn_families, Synth, SynthSpec};

#[derive(Serialize)]
struct SynthView {
    file: String,
    distribution: &'static str,
    seed: u64,
    maneuvers: usize,
    primitives: usize,
    families: usize,
    bytes: u64,
}

pub fn run(args: &SynthArgs, json: bool) -> Result<()> {
    let vehicle = load_vehicle(&args.vehicle)?;
    let families = turn_families(&vehicle).map_err(anyhow::Error::msg)?;
    let spec = SynthSpec {
        maneuvers: args.maneuvers,
        distribution: args.distribution,
        seed: args.seed,
        actions_per_maneuver: args.actions_per_maneuver.map(usize::from),
        closure: Closure::default(),
    };
    let synth = Synth::new(spec, &families).map_err(anyhow::Error::msg)?;
    let path = &args.out;
    let file = std::fs::File::create(path).with_context(|| format!("cannot write library {}", path.display()))?;
    let write = |e: std::io::Error| anyhow::anyhow!("cannot write library {}: {e}", path.display());
    let mut out = LibraryWriter::new(BufWriter::with_capacity(1 << 20, file)).map_err(write)?;
    let mut primitives = 0;
    for m in synth {
        primitives += m.actions.len();
        out.push(&m).map_err(write)?;
    }
    let maneuvers = out.count();
    out.finish().map_err(write)?;
    let view = SynthView {
        file: path.display().to_string(),
        distribution: args.distribution.as_str(),
        seed: args.seed,
        maneuvers,
        primitives,
        families: families.len(),
        bytes: std::fs::metadata(path).map(|m| m.len()).unwrap_or(0),
    };
    if json {
        return emit_json(&view);
    }
    emit(&format!(
        "wrote {} {} maneuvers ({} primitives, {} turn families, seed {}) to {} ({} bytes)\n",
        view.maneuvers, view.distribution, view.primitives, view.families, view.seed, view.file, view.bytes
    ))?;
    Ok(())
}
