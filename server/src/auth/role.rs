//! The roles a key can hold. Each role includes every right of the roles
//! below it, so a check is one comparison.

use std::fmt;

/// What a key may do: `Reader` < `Vehicle` < `Operator`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Role {
    /// Read the library and the jobs (stats, maneuvers, primitives, jobs).
    Reader,
    /// A flying vehicle: reader, plus lookups, plans and outcome reports.
    Vehicle,
    /// Everything: training jobs, cancelling, import and export.
    Operator,
}

impl Role {
    pub const ALL: [Role; 3] = [Role::Reader, Role::Vehicle, Role::Operator];

    pub fn as_str(self) -> &'static str {
        match self {
            Role::Reader => "reader",
            Role::Vehicle => "vehicle",
            Role::Operator => "operator",
        }
    }

    pub fn parse(s: &str) -> Result<Role, String> {
        Role::ALL
            .into_iter()
            .find(|r| r.as_str() == s)
            .ok_or_else(|| format!("unknown role `{s}`; roles: reader, vehicle, operator"))
    }

    /// Whether a key with this role may do what `needed` guards.
    pub fn allows(self, needed: Role) -> bool {
        self >= needed
    }
}

impl fmt::Display for Role {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn roles_nest() {
        assert!(Role::Operator.allows(Role::Vehicle) && Role::Operator.allows(Role::Reader));
        assert!(Role::Vehicle.allows(Role::Reader) && !Role::Vehicle.allows(Role::Operator));
        assert!(!Role::Reader.allows(Role::Vehicle));
        for r in Role::ALL {
            assert_eq!(Role::parse(r.as_str()), Ok(r));
        }
        assert!(Role::parse("admin").unwrap_err().contains("unknown role `admin`"));
    }
}
