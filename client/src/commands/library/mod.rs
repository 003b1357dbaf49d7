//! `swoop library`: look into a swoop server's library and move it as a
//! portable file. One connection per command; every subcommand has `--json`.

mod list;
mod plot;
mod show;
mod stats;
mod synth;
mod transfer;
mod view;

use crate::args::{LibraryArgs, LibraryCommand};
use crate::remote::{self, Remote};
use anyhow::Result;

pub fn run(args: LibraryArgs) -> Result<()> {
    if let LibraryCommand::Synth(synth) = &args.command {
        return synth::run(synth, args.json);
    }
    let runtime = remote::runtime()?;
    runtime.block_on(async {
        let remote = Remote::connect(&args.server).await?;
        match &args.command {
            LibraryCommand::Stats => stats::run(&remote, args.json).await,
            LibraryCommand::Ls(list) => list::run(&remote, list, args.json).await,
            LibraryCommand::Show { id } => show::run(&remote, *id, args.json).await,
            LibraryCommand::Plot { maneuver, out } => plot::run(&remote, *maneuver, out, args.json).await,
            LibraryCommand::Export { file } => transfer::export(&remote, file, args.json).await,
            LibraryCommand::Import { file, replace } => transfer::import(&remote, file, *replace, args.json).await,
            LibraryCommand::Synth(_) => unreachable!("synth runs without a server"),
        }
    })
}
