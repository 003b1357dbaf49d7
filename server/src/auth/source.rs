//! Where the keys come from, read again on SIGHUP: the config file's
//! `[[api_keys]]` and the `SWOOP_API_KEYS` list the process started with.

use super::keys::{parse_key_list, ApiKey, KeyEntry, KeySet};
use serde::Deserialize;
use std::path::PathBuf;

#[derive(Debug, Clone, Default)]
pub struct KeySource {
    /// The TOML config file, whose `api_keys` are read at start and on every reload.
    pub config: Option<PathBuf>,
    /// `SWOOP_API_KEYS` (or `--api-keys`) as given at start.
    pub list: Option<String>,
}

/// Only the keys of the config file; the rest of it is the settings' business.
#[derive(Deserialize)]
struct KeysOnly {
    #[serde(default)]
    api_keys: Vec<KeyEntry>,
}

impl KeySource {
    /// Every key of both sources, validated; an error names the source and the key.
    pub fn load(&self) -> Result<KeySet, String> {
        let mut keys: Vec<ApiKey> = Vec::new();
        if let Some(path) = &self.config {
            let text = std::fs::read_to_string(path)
                .map_err(|e| format!("cannot read config file {}: {e}", path.display()))?;
            let file: KeysOnly =
                toml::from_str(&text).map_err(|e| format!("invalid config file {}: {e}", path.display()))?;
            for entry in &file.api_keys {
                keys.push(ApiKey::from_entry(entry).map_err(|e| format!("{}: api_keys: {e}", path.display()))?);
            }
        }
        if let Some(list) = &self.list {
            keys.extend(parse_key_list(list).map_err(|e| format!("SWOOP_API_KEYS: {e}"))?);
        }
        KeySet::new(keys)
    }
}
