//! API keys: where they come from (`name:role:secret` lists, config
//! entries holding a secret or its SHA-256) and how a presented key is
//! checked. Only digests are kept in memory; a presented key is hashed and
//! compared against every stored digest in constant time, so neither the
//! comparison nor which key matched shows in the timing.

use super::role::Role;
use serde::Deserialize;
use sha2::{Digest, Sha256};
use subtle::ConstantTimeEq;

/// Shortest secret accepted: a key short enough to guess is no key.
pub const MIN_SECRET_CHARS: usize = 16;

/// One key as written in the config file's `[[api_keys]]`: a name, a role,
/// and either the secret itself or its SHA-256 in hex.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KeyEntry {
    pub name: String,
    pub role: String,
    pub secret: Option<String>,
    pub sha256: Option<String>,
}

/// A validated key: its name (logged), its role, the digest of its secret.
#[derive(Clone)]
pub struct ApiKey {
    pub name: String,
    pub role: Role,
    digest: [u8; 32],
}

impl std::fmt::Debug for ApiKey {
    // The digest stays out of logs and panics too.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ApiKey")
            .field("name", &self.name)
            .field("role", &self.role)
            .finish_non_exhaustive()
    }
}

/// Who made a request: the matched key's name and role.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Caller {
    pub name: String,
    pub role: Role,
}

fn sha256(bytes: &[u8]) -> [u8; 32] {
    Sha256::digest(bytes).into()
}

fn valid_name(name: &str) -> Result<(), String> {
    let ok = !name.is_empty()
        && name.len() <= 64
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'));
    if ok {
        Ok(())
    } else {
        Err(format!(
            "key name `{name}` must be 1-64 characters of letters, digits, `-`, `_` or `.`"
        ))
    }
}

fn valid_secret(name: &str, secret: &str) -> Result<(), String> {
    if secret.chars().count() < MIN_SECRET_CHARS {
        return Err(format!(
            "key `{name}`: the secret must be at least {MIN_SECRET_CHARS} characters"
        ));
    }
    if secret.chars().any(|c| c.is_whitespace() || c.is_control()) {
        return Err(format!("key `{name}`: the secret must not contain whitespace"));
    }
    Ok(())
}

fn parse_hex_digest(name: &str, hex: &str) -> Result<[u8; 32], String> {
    let bad = || format!("key `{name}`: sha256 must be 64 hex digits");
    let hex = hex.trim();
    if hex.len() != 64 || !hex.is_ascii() {
        return Err(bad());
    }
    let mut out = [0u8; 32];
    for (i, byte) in out.iter_mut().enumerate() {
        *byte = u8::from_str_radix(&hex[2 * i..2 * i + 2], 16).map_err(|_| bad())?;
    }
    Ok(out)
}

impl ApiKey {
    pub fn from_secret(name: &str, role: Role, secret: &str) -> Result<ApiKey, String> {
        valid_name(name)?;
        valid_secret(name, secret)?;
        Ok(ApiKey {
            name: name.to_string(),
            role,
            digest: sha256(secret.as_bytes()),
        })
    }

    pub fn from_entry(entry: &KeyEntry) -> Result<ApiKey, String> {
        valid_name(&entry.name)?;
        let role = Role::parse(&entry.role).map_err(|e| format!("key `{}`: {e}", entry.name))?;
        match (&entry.secret, &entry.sha256) {
            (Some(secret), None) => ApiKey::from_secret(&entry.name, role, secret),
            (None, Some(hex)) => Ok(ApiKey {
                name: entry.name.clone(),
                role,
                digest: parse_hex_digest(&entry.name, hex)?,
            }),
            _ => Err(format!(
                "key `{}`: give exactly one of `secret` and `sha256`",
                entry.name
            )),
        }
    }
}

/// `SWOOP_API_KEYS`: comma-separated `name:role:secret` (the secret may
/// itself contain `:`). Empty items are skipped.
pub fn parse_key_list(list: &str) -> Result<Vec<ApiKey>, String> {
    list.split(',')
        .map(str::trim)
        .filter(|item| !item.is_empty())
        .map(|item| {
            let mut parts = item.splitn(3, ':');
            let (Some(name), Some(role), Some(secret)) = (parts.next(), parts.next(), parts.next()) else {
                let name = item.split(':').next().unwrap_or("");
                return Err(format!("API key `{name}:…` must be written name:role:secret"));
            };
            let role = Role::parse(role).map_err(|e| format!("key `{name}`: {e}"))?;
            ApiKey::from_secret(name, role, secret)
        })
        .collect()
}

/// The keys in force at one time. Empty means authentication is off.
#[derive(Debug, Clone, Default)]
pub struct KeySet {
    keys: Vec<ApiKey>,
}

impl KeySet {
    /// Refuses two keys with the same secret: which role would it carry?
    pub fn new(keys: Vec<ApiKey>) -> Result<KeySet, String> {
        for (i, a) in keys.iter().enumerate() {
            if let Some(b) = keys[..i].iter().find(|b| bool::from(b.digest.ct_eq(&a.digest))) {
                return Err(format!("keys `{}` and `{}` have the same secret", b.name, a.name));
            }
        }
        Ok(KeySet { keys })
    }

    pub fn len(&self) -> usize {
        self.keys.len()
    }

    pub fn is_empty(&self) -> bool {
        self.keys.is_empty()
    }

    pub fn names(&self) -> Vec<&str> {
        self.keys.iter().map(|k| k.name.as_str()).collect()
    }

    /// The caller a presented secret belongs to. Every stored digest is
    /// compared, match or not, so the time does not depend on which matched.
    pub fn verify(&self, presented: &str) -> Option<Caller> {
        let digest = sha256(presented.as_bytes());
        let mut found: Option<&ApiKey> = None;
        for key in &self.keys {
            if bool::from(key.digest.ct_eq(&digest)) {
                found = Some(key);
            }
        }
        found.map(|k| Caller {
            name: k.name.clone(),
            role: k.role,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SECRET: &str = "0123456789abcdef-fleet";

    #[test]
    fn a_key_list_parses_and_verifies() {
        let keys = parse_key_list(" ops:operator:aaaaaaaaaaaaaaaa:with:colons , fleet:vehicle:0123456789abcdef-fleet,")
            .unwrap();
        let set = KeySet::new(keys).unwrap();
        assert_eq!(set.names(), ["ops", "fleet"]);
        let caller = set.verify("aaaaaaaaaaaaaaaa:with:colons").unwrap();
        assert_eq!((caller.name.as_str(), caller.role), ("ops", Role::Operator));
        assert_eq!(set.verify(SECRET).unwrap().role, Role::Vehicle);
        assert!(set.verify("0123456789abcdef-flee").is_none());
        assert!(set.verify("").is_none());
    }

    #[test]
    fn bad_lists_name_the_problem() {
        assert!(parse_key_list("ops:operator").unwrap_err().contains("name:role:secret"));
        assert!(parse_key_list("ops:root:0123456789abcdef")
            .unwrap_err()
            .contains("unknown role `root`"));
        assert!(parse_key_list("ops:reader:short").unwrap_err().contains("at least 16"));
        assert!(parse_key_list("o ps:reader:0123456789abcdef")
            .unwrap_err()
            .contains("key name"));
        let twice = parse_key_list("a:reader:0123456789abcdef,b:operator:0123456789abcdef").unwrap();
        assert!(KeySet::new(twice).unwrap_err().contains("same secret"));
    }

    #[test]
    fn a_config_entry_may_hold_the_digest_instead_of_the_secret() {
        let hex: String = sha256(SECRET.as_bytes()).iter().map(|b| format!("{b:02x}")).collect();
        let entry = KeyEntry {
            name: "fleet".into(),
            role: "vehicle".into(),
            secret: None,
            sha256: Some(hex.to_uppercase()),
        };
        let set = KeySet::new(vec![ApiKey::from_entry(&entry).unwrap()]).unwrap();
        assert_eq!(set.verify(SECRET).unwrap().name, "fleet");
        let both = KeyEntry {
            secret: Some(SECRET.into()),
            ..entry.clone()
        };
        assert!(ApiKey::from_entry(&both).unwrap_err().contains("exactly one"));
        let short = KeyEntry {
            sha256: Some("abc".into()),
            ..entry
        };
        assert!(ApiKey::from_entry(&short).unwrap_err().contains("64 hex digits"));
    }

    #[test]
    fn debug_output_never_shows_the_digest() {
        let key = ApiKey::from_secret("fleet", Role::Vehicle, SECRET).unwrap();
        let shown = format!("{key:?}");
        assert!(shown.contains("fleet") && !shown.contains("digest"));
    }
}
