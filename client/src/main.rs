//! `swoop`: fly simulated quadcopters over swoop's courses, learn motion
//! primitives, and use a swoop server's library over gRPC. Errors are one
//! line on stderr (`swoop: error: ...`) with a non-zero exit.

mod args;
mod commands;
mod course_file;
mod fleet;
mod output;
mod percentiles;
mod plot;
mod remote;
mod summary;
mod table;

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    let cli = match args::Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            use clap::error::ErrorKind;
            if matches!(e.kind(), ErrorKind::DisplayHelp | ErrorKind::DisplayVersion) {
                print!("{e}");
                return ExitCode::SUCCESS;
            }
            if e.kind() == ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand {
                eprint!("{e}");
                return ExitCode::from(2);
            }
            eprintln!("swoop: {}", first_paragraph(&e.to_string()));
            return ExitCode::from(2);
        }
    };
    remote::credentials::set(remote::credentials::Credentials {
        api_key: cli.api_key.clone().filter(|k| !k.trim().is_empty()),
        ca_file: cli.ca_file.clone(),
    });
    match commands::run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("swoop: error: {}", format!("{e:#}").replace('\n', " "));
            ExitCode::FAILURE
        }
    }
}

/// Clap's message is several lines; the first paragraph names the problem
/// (with a missing argument, on the indented lines after the first).
fn first_paragraph(text: &str) -> String {
    let words: Vec<&str> = text
        .lines()
        .take_while(|l| !l.trim().is_empty())
        .map(str::trim)
        .collect();
    if words.is_empty() {
        "error: bad arguments".to_string()
    } else {
        words.join(" ")
    }
}
