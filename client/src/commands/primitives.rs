//! Where the agent's primitives come from: a local library file, or a swoop
//! server asked turn by turn over gRPC.

use super::load_library;
use crate::remote::{self, Remote, RemoteLibrary};
use anyhow::{bail, Result};
use std::path::PathBuf;
use swoop_core::library::{Library, PrimitiveSource};
use tokio::runtime::Runtime;

#[allow(clippy::large_enum_variant)] // one per command, never moved in a loop
pub enum Primitives {
    Local(Library),
    Remote {
        library: RemoteLibrary,
        /// Kept alive as long as the source that blocks on it.
        _runtime: Runtime,
    },
}

impl Primitives {
    /// `--library FILE`, else `--server URL` (or env `SWOOP_SERVER`);
    /// `needed_by` names the option that needs one, for the error.
    pub fn open(library: &Option<PathBuf>, server: &Option<String>, needed_by: &str) -> Result<Primitives> {
        if let Some(path) = library {
            return Ok(Primitives::Local(load_library(path)?));
        }
        match remote::server_or_env(server, false) {
            Some(url) => Self::connect(&url),
            None => bail!("{needed_by} needs --library FILE or --server URL (or the env SWOOP_SERVER)"),
        }
    }

    /// Connect now, so an unreachable server fails before any flight.
    pub fn connect(url: &str) -> Result<Primitives> {
        let runtime = remote::runtime()?;
        let remote = runtime.block_on(Remote::connect(url))?;
        let library = RemoteLibrary::new(remote, runtime.handle().clone());
        Ok(Primitives::Remote {
            library,
            _runtime: runtime,
        })
    }

    pub fn source(&self) -> &dyn PrimitiveSource {
        match self {
            Primitives::Local(library) => library,
            Primitives::Remote { library, .. } => library,
        }
    }

    /// After the flights: fail if the server missed any lookup.
    pub fn check(&self) -> Result<()> {
        match self {
            Primitives::Local(_) => Ok(()),
            Primitives::Remote { library, .. } => library.check(),
        }
    }
}
