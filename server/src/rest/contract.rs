//! Who may call what: the role each REST operation requires, as data. The
//! OpenAPI document's `security` entries are generated from this table, and
//! the authentication middleware checks requests against the same table, so
//! the contract and the enforcement cannot disagree.

use std::fmt;

/// A caller's role, least to most trusted. Each role includes the ones
/// below it (an operator may do what a vehicle or a reader may).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Role {
    /// Browses the library and the jobs.
    Reader,
    /// A vehicle in the fleet: asks the switch, plans, reports outcomes.
    Vehicle,
    /// Runs the service: trains, cancels, imports and exports libraries.
    Operator,
}

impl Role {
    pub const ALL: [Role; 3] = [Role::Reader, Role::Vehicle, Role::Operator];

    /// The role's name as API keys and the document spell it.
    pub fn as_str(self) -> &'static str {
        match self {
            Role::Reader => "reader",
            Role::Vehicle => "vehicle",
            Role::Operator => "operator",
        }
    }

    pub fn parse(s: &str) -> Option<Role> {
        Role::ALL.into_iter().find(|r| r.as_str() == s)
    }

    /// Whether a caller holding `self` may call an operation that requires `needed`.
    pub fn grants(self, needed: Role) -> bool {
        self >= needed
    }
}

impl fmt::Display for Role {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// One REST operation and the role it requires (`None`: open to anyone).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Access {
    /// Lower-case HTTP method, as in `rest::ROUTES`.
    pub method: &'static str,
    /// The path template, as in `rest::ROUTES` (`/v1/jobs/{id}`).
    pub path: &'static str,
    pub role: Option<Role>,
}

const fn open(method: &'static str, path: &'static str) -> Access {
    Access {
        method,
        path,
        role: None,
    }
}

const fn needs(role: Role, method: &'static str, path: &'static str) -> Access {
    Access {
        method,
        path,
        role: Some(role),
    }
}

/// Every route with its required role; a test checks it lists exactly `rest::ROUTES`.
pub const ACCESS: &[Access] = &[
    open("get", "/healthz"),
    open("get", "/readyz"),
    open("get", "/openapi.json"),
    open("get", "/metrics"),
    needs(Role::Reader, "get", "/v1/stats"),
    needs(Role::Reader, "get", "/v1/maneuvers"),
    needs(Role::Reader, "get", "/v1/maneuvers/{id}"),
    needs(Role::Reader, "get", "/v1/primitives"),
    needs(Role::Reader, "get", "/v1/primitives/{id}"),
    needs(Role::Reader, "get", "/v1/jobs"),
    needs(Role::Reader, "get", "/v1/jobs/{id}"),
    needs(Role::Reader, "get", "/v1/jobs/{id}/events"),
    needs(Role::Vehicle, "post", "/v1/lookup"),
    needs(Role::Vehicle, "post", "/v1/lookup/batch"),
    needs(Role::Vehicle, "post", "/v1/plans"),
    needs(Role::Vehicle, "post", "/v1/outcomes"),
    needs(Role::Operator, "post", "/v1/jobs"),
    needs(Role::Operator, "delete", "/v1/jobs/{id}"),
    needs(Role::Operator, "get", "/v1/library/export"),
    needs(Role::Operator, "post", "/v1/library/import"),
];

/// The table's entry for a request: `method` in any case, `path` either a
/// template (`/v1/jobs/{id}`) or a concrete request path (`/v1/jobs/17`,
/// no query string). `None` for a route the server does not have (it
/// answers those 404 or 405 without touching any data).
pub fn access(method: &str, path: &str) -> Option<&'static Access> {
    ACCESS
        .iter()
        .find(|a| a.method.eq_ignore_ascii_case(method) && path_matches(a.path, path))
}

/// The role a request needs: `None` when the route is open to anyone or
/// is not a route at all (see [`access`] to tell the two apart).
pub fn required_role(method: &str, path: &str) -> Option<Role> {
    access(method, path).and_then(|a| a.role)
}

/// Whether `path` is `template` with each `{param}` standing for one
/// non-empty segment.
fn path_matches(template: &str, path: &str) -> bool {
    let (mut t, mut p) = (template.split('/'), path.split('/'));
    loop {
        match (t.next(), p.next()) {
            (None, None) => return true,
            (Some(ts), Some(ps)) => {
                let param = ts.starts_with('{') && ts.ends_with('}');
                if !(ts == ps || (param && !ps.is_empty())) {
                    return false;
                }
            }
            _ => return false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeSet;

    #[test]
    fn the_table_lists_exactly_the_routes() {
        let table: BTreeSet<(&str, &str)> = ACCESS.iter().map(|a| (a.method, a.path)).collect();
        let routes: BTreeSet<(&str, &str)> = crate::rest::ROUTES.iter().copied().collect();
        assert_eq!(table, routes);
        assert_eq!(table.len(), ACCESS.len(), "a route is listed twice");
    }

    #[test]
    fn templates_and_concrete_paths_match() {
        assert_eq!(required_role("GET", "/v1/jobs/17"), Some(Role::Reader));
        assert_eq!(required_role("DELETE", "/v1/jobs/17"), Some(Role::Operator));
        assert_eq!(required_role("get", "/v1/jobs/{id}/events"), Some(Role::Reader));
        assert_eq!(required_role("POST", "/v1/jobs"), Some(Role::Operator));
        assert_eq!(required_role("POST", "/v1/lookup/batch"), Some(Role::Vehicle));
        assert_eq!(required_role("GET", "/healthz"), None);
        assert!(access("GET", "/healthz").is_some());
        assert!(access("GET", "/v1/jobs/").is_none());
        assert!(access("GET", "/v1/jobs/1/events/2").is_none());
        assert!(access("PUT", "/v1/lookup").is_none());
    }

    #[test]
    fn roles_nest() {
        assert!(Role::Operator.grants(Role::Reader) && Role::Operator.grants(Role::Vehicle));
        assert!(Role::Vehicle.grants(Role::Reader) && !Role::Vehicle.grants(Role::Operator));
        assert!(!Role::Reader.grants(Role::Vehicle));
        for r in Role::ALL {
            assert_eq!(Role::parse(r.as_str()), Some(r));
        }
    }
}
