//! Core's streamed library reader timed over a library file: the parser's
//! stage of an import without the server (what BENCHMARKS.md's import
//! paragraphs measure it with). Prints maneuvers, actions and seconds.
//!
//! `cargo run --release --example read_library -- FILE`

use std::time::Instant;
use swoop_core::library::{read_maneuvers, ReadOptions};

fn main() -> Result<(), String> {
    let path = std::env::args().nth(1).ok_or("usage: read_library FILE")?;
    let file = std::fs::File::open(&path).map_err(|e| format!("{path}: {e}"))?;
    let options = ReadOptions {
        whole_float_integers: true,
    };
    let started = Instant::now();
    let mut actions = 0usize;
    let maneuvers = read_maneuvers(file, &path, options, |_, m| {
        actions += m.actions.len();
        Ok::<(), String>(())
    })
    .map_err(|e| e.to_string())?;
    println!(
        "{{\"maneuvers\":{maneuvers},\"actions\":{actions},\"seconds\":{:.3}}}",
        started.elapsed().as_secs_f64()
    );
    Ok(())
}
