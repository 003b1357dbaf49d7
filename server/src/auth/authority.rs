//! The keys in force and the check every request goes through. The key set
//! is swapped whole on reload, so a request sees the old set or the new one,
//! never a mix, and no connection is dropped.

use super::keys::{Caller, KeySet};
use super::policy::Access;
use super::role::Role;
use super::source::KeySource;
use crate::app::AppError;
use arc_swap::ArcSwap;
use http::HeaderMap;
use std::sync::Arc;

pub struct Authority {
    keys: ArcSwap<KeySet>,
    source: KeySource,
    /// Fixed at start: a reload that leaves no key locks every guarded call
    /// out instead of opening the server.
    enabled: bool,
    /// `/metrics` needs a `reader` key.
    metrics_keyed: bool,
}

/// Which transport is asking, for the words of the hint.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Transport {
    Rest,
    Grpc,
}

impl Authority {
    pub fn new(source: KeySource, metrics_keyed: bool) -> Result<Authority, String> {
        let keys = source.load()?;
        Ok(Authority {
            enabled: !keys.is_empty(),
            keys: ArcSwap::from_pointee(keys),
            source,
            metrics_keyed,
        })
    }

    /// No keys: every call is allowed (the server then listens on loopback only, or with `--insecure`).
    pub fn open() -> Authority {
        Authority {
            keys: ArcSwap::from_pointee(KeySet::default()),
            source: KeySource::default(),
            enabled: false,
            metrics_keyed: false,
        }
    }

    pub fn enabled(&self) -> bool {
        self.enabled
    }

    pub fn key_count(&self) -> usize {
        self.keys.load().len()
    }

    /// Read the sources again; on an error the old keys stay in force.
    pub fn reload(&self) -> Result<Vec<String>, String> {
        if !self.enabled {
            return Err("authentication is off (no keys at start); restart to turn it on".into());
        }
        let keys = self.source.load()?;
        let names = keys.names().iter().map(|s| s.to_string()).collect();
        self.keys.store(Arc::new(keys));
        Ok(names)
    }

    /// Allow or refuse a call to `what` (`POST /v1/jobs`, an RPC path).
    /// `Ok(None)`: allowed without a key (open, or authentication off).
    pub fn check(
        &self,
        headers: &HeaderMap,
        access: Access,
        what: &str,
        transport: Transport,
    ) -> Result<Option<Caller>, AppError> {
        let needed = match access {
            Access::Open => return Ok(None),
            Access::Metrics if !self.metrics_keyed => return Ok(None),
            Access::Metrics => Role::Reader,
            Access::Needs(role) => role,
        };
        if !self.enabled {
            return Ok(None);
        }
        let hint = match transport {
            Transport::Rest => "send `Authorization: Bearer KEY` or `x-api-key: KEY`",
            Transport::Grpc => "send metadata `authorization: Bearer KEY`",
        };
        let Some(presented) = presented_key(headers) else {
            return Err(AppError::Unauthenticated(format!(
                "{what} needs an API key with role {needed}: {hint}"
            )));
        };
        let Some(caller) = self.keys.load().verify(presented) else {
            return Err(AppError::Unauthenticated(format!(
                "the API key is not valid (unknown or revoked); {what} needs role {needed}"
            )));
        };
        if !caller.role.allows(needed) {
            return Err(AppError::PermissionDenied(format!(
                "{what} needs role {needed}; key `{}` has role {}",
                caller.name, caller.role
            )));
        }
        Ok(Some(caller))
    }
}

/// `Authorization: Bearer KEY` (scheme in any case), else `x-api-key: KEY`.
fn presented_key(headers: &HeaderMap) -> Option<&str> {
    if let Some(value) = headers.get(http::header::AUTHORIZATION).and_then(|v| v.to_str().ok()) {
        let (scheme, key) = value.trim().split_once(' ')?;
        return scheme.eq_ignore_ascii_case("bearer").then(|| key.trim());
    }
    headers.get("x-api-key").and_then(|v| v.to_str().ok()).map(str::trim)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::auth::keys::{parse_key_list, KeySet};

    fn authority(list: &str) -> Authority {
        Authority {
            keys: ArcSwap::from_pointee(KeySet::new(parse_key_list(list).unwrap()).unwrap()),
            source: KeySource::default(),
            enabled: true,
            metrics_keyed: false,
        }
    }

    fn headers(pairs: &[(&'static str, &str)]) -> HeaderMap {
        let mut h = HeaderMap::new();
        for (k, v) in pairs {
            h.insert(*k, v.parse().unwrap());
        }
        h
    }

    #[test]
    fn missing_wrong_and_weak_keys_are_refused_with_the_role_needed() {
        let a = authority("car:vehicle:vvvvvvvvvvvvvvvvvvvv,boss:operator:oooooooooooooooooooo");
        let jobs = Access::Needs(Role::Operator);
        let e = a
            .check(&headers(&[]), jobs, "POST /v1/jobs", Transport::Rest)
            .unwrap_err();
        assert!(matches!(&e, AppError::Unauthenticated(m) if m.contains("role operator") && m.contains("Bearer")));
        let e = a
            .check(
                &headers(&[("authorization", "Bearer nope")]),
                jobs,
                "POST /v1/jobs",
                Transport::Rest,
            )
            .unwrap_err();
        assert!(matches!(e, AppError::Unauthenticated(_)));
        let car = headers(&[("authorization", "bearer vvvvvvvvvvvvvvvvvvvv")]);
        let e = a.check(&car, jobs, "POST /v1/jobs", Transport::Rest).unwrap_err();
        assert!(
            matches!(&e, AppError::PermissionDenied(m) if m.contains("needs role operator; key `car` has role vehicle"))
        );
        let ok = a.check(&car, Access::Needs(Role::Reader), "GET /v1/stats", Transport::Rest);
        assert_eq!(ok.unwrap().unwrap().name, "car");
        let boss = headers(&[("x-api-key", "oooooooooooooooooooo")]);
        assert_eq!(
            a.check(&boss, jobs, "x", Transport::Grpc).unwrap().unwrap().role,
            Role::Operator
        );
        assert_eq!(
            a.check(&headers(&[]), Access::Open, "GET /healthz", Transport::Rest)
                .unwrap(),
            None
        );
        assert_eq!(
            a.check(&headers(&[]), Access::Metrics, "GET /metrics", Transport::Rest)
                .unwrap(),
            None
        );
    }

    #[test]
    fn with_no_keys_everything_is_allowed() {
        let a = Authority::open();
        let r = a.check(
            &headers(&[]),
            Access::Needs(Role::Operator),
            "POST /v1/jobs",
            Transport::Rest,
        );
        assert_eq!(r.unwrap(), None);
    }
}
