//! The store's import writer timed alone: a synthetic clustered library's
//! batches (their columns' text prepared first, as the parser's stage does)
//! written into a fresh SQLite file in one transaction and committed, with
//! no parser, transport or index beside it. Prints seconds for the writes
//! and the commit.
//!
//! `cargo run --release --example store_import -- MANEUVERS [DIR]`

use std::time::Instant;
use swoop_core::library::Closure;
use swoop_core::synth::{turn_families, Distribution, Synth, SynthSpec};
use swoop_core::vehicle::Vehicle;
use swoop_server::store::{ImportBatch, Store};

#[tokio::main]
async fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: store_import MANEUVERS [DIR]";
    let maneuvers: usize = args.first().and_then(|a| a.parse().ok()).ok_or(usage)?;
    let dir = args.get(1).map_or_else(std::env::temp_dir, std::path::PathBuf::from);
    let families = turn_families(&Vehicle::default())?;
    let spec = SynthSpec {
        maneuvers,
        distribution: Distribution::Clustered,
        seed: 1,
        actions_per_maneuver: None,
        closure: Closure::default(),
    };
    let all: Vec<_> = Synth::new(spec, &families)?.collect();
    let batches: Vec<ImportBatch> = all.chunks(1024).map(|c| ImportBatch::new(c.to_vec())).collect();
    let path = dir.join(format!("swoop-store-import-{}.db", std::process::id()));
    let store = Store::open(&format!("sqlite://{}", path.display()))
        .await
        .map_err(|e| e.to_string())?;
    let started = Instant::now();
    let mut import = store.begin_import(false).await.map_err(|e| e.to_string())?;
    for batch in batches {
        import.write(batch).await.map_err(|e| e.to_string())?;
    }
    let written_s = started.elapsed().as_secs_f64();
    import.commit().await.map_err(|e| e.to_string())?;
    let commit_s = started.elapsed().as_secs_f64() - written_s;
    store.end_import().await.map_err(|e| e.to_string())?;
    println!("{{\"maneuvers\":{maneuvers},\"written_s\":{written_s:.3},\"commit_s\":{commit_s:.3}}}");
    drop(store);
    for suffix in ["", "-wal", "-shm"] {
        let _ = std::fs::remove_file(format!("{}{suffix}", path.display()));
    }
    Ok(())
}
