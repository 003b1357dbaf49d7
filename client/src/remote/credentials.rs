//! What the CLI proves itself with on every remote command: the API key
//! (`--api-key` / `SWOOP_API_KEY`) and, for `https://` servers, the CA file
//! (`--ca-file` / `SWOOP_CA_FILE`). Set once from the arguments in `main`.

use std::path::PathBuf;
use std::sync::OnceLock;

#[derive(Debug, Clone, Default)]
pub struct Credentials {
    pub api_key: Option<String>,
    pub ca_file: Option<PathBuf>,
}

static CREDENTIALS: OnceLock<Credentials> = OnceLock::new();

/// Called once, before any command runs; a second call is ignored.
pub fn set(credentials: Credentials) {
    let _ = CREDENTIALS.set(credentials);
}

/// The credentials set at start, or none (tests, the demo).
pub fn get() -> Credentials {
    CREDENTIALS.get().cloned().unwrap_or_default()
}
