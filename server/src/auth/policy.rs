//! Which role each route and RPC needs: the one table both transports and
//! the API contract read, so a route cannot be added without a decision.

use super::role::Role;

/// What a route or RPC needs to be called.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Access {
    /// Health, readiness, the contract: open so probes and clients can find out how to connect.
    Open,
    /// `/metrics`: open unless the config says `metrics_requires_key`, then `reader`.
    Metrics,
    Needs(Role),
}

/// A REST route by method (lower case) and axum path template; `None` for an unknown route.
pub fn rest_access(method: &str, route: &str) -> Option<Access> {
    use Role::*;
    let access = match (method, route) {
        ("get", "/healthz" | "/readyz" | "/openapi.json") => Access::Open,
        ("get", "/metrics") => Access::Metrics,
        (
            "get",
            "/v1/stats"
            | "/v1/maneuvers"
            | "/v1/maneuvers/{id}"
            | "/v1/primitives"
            | "/v1/primitives/{id}"
            | "/v1/jobs"
            | "/v1/jobs/{id}"
            | "/v1/jobs/{id}/events",
        ) => Access::Needs(Reader),
        ("post", "/v1/lookup" | "/v1/lookup/batch" | "/v1/plans" | "/v1/outcomes") => Access::Needs(Vehicle),
        ("post", "/v1/jobs" | "/v1/library/import") | ("delete", "/v1/jobs/{id}") | ("get", "/v1/library/export") => {
            Access::Needs(Operator)
        }
        _ => return None,
    };
    Some(access)
}

/// A gRPC method by its path (`/swoop.v1.LibraryService/Lookup`). Health
/// and reflection are open; a method this server does not know needs
/// `reader`, so probing for methods tells a stranger nothing.
pub fn grpc_access(path: &str) -> Access {
    use Role::*;
    let Some((service, method)) = path.trim_start_matches('/').split_once('/') else {
        return Access::Needs(Reader);
    };
    match (service, method) {
        ("grpc.health.v1.Health", _)
        | ("grpc.reflection.v1.ServerReflection", _)
        | ("grpc.reflection.v1alpha.ServerReflection", _) => Access::Open,
        (
            "swoop.v1.LibraryService",
            "GetManeuver" | "ListManeuvers" | "GetPrimitive" | "ListPrimitives" | "GetStats",
        )
        | ("swoop.v1.TrainingService", "GetJob" | "ListJobs" | "WatchJob") => Access::Needs(Reader),
        ("swoop.v1.LibraryService", "Lookup" | "BatchLookup" | "ReportOutcome")
        | ("swoop.v1.PlannerService", "Plan") => Access::Needs(Vehicle),
        (
            "swoop.v1.LibraryService",
            "ExportLibrary" | "ImportLibrary" | "ExportLibraryStream" | "ImportLibraryStream",
        )
        | ("swoop.v1.TrainingService", "SubmitJob" | "CancelJob") => Access::Needs(Operator),
        _ => Access::Needs(Reader),
    }
}

/// Whether a REST call changes the library or the jobs: these are logged with the key's name.
pub fn rest_mutates(method: &str, route: &str) -> bool {
    matches!(
        (method, route),
        ("post", "/v1/outcomes" | "/v1/jobs" | "/v1/library/import") | ("delete", "/v1/jobs/{id}")
    )
}

/// The same for an RPC path.
pub fn grpc_mutates(path: &str) -> bool {
    matches!(
        path.rsplit('/').next(),
        Some("ImportLibrary" | "ImportLibraryStream" | "ReportOutcome" | "SubmitJob" | "CancelJob")
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_rest_route_has_an_access_rule() {
        for (method, path) in crate::rest::ROUTES {
            assert!(
                rest_access(method, path).is_some(),
                "{method} {path} has no access rule"
            );
        }
        assert_eq!(rest_access("post", "/v1/nothing"), None);
    }

    #[test]
    fn every_rpc_of_the_proto_has_a_deliberate_rule() {
        // Methods from the compiled descriptor, so a new RPC shows up here.
        use prost::Message;
        let set = prost_types::FileDescriptorSet::decode(swoop_proto::FILE_DESCRIPTOR_SET).unwrap();
        let mut n = 0;
        for file in &set.file {
            for service in &file.service {
                for method in &service.method {
                    let path = format!("/{}.{}/{}", file.package(), service.name(), method.name());
                    let access = grpc_access(&path);
                    assert!(matches!(access, Access::Needs(_)), "{path} is open");
                    n += 1;
                }
            }
        }
        assert!(n >= 16, "only {n} RPCs found");
        assert_eq!(grpc_access("/grpc.health.v1.Health/Check"), Access::Open);
        assert_eq!(
            grpc_access("/swoop.v1.LibraryService/ImportLibrary"),
            Access::Needs(Role::Operator)
        );
    }

    #[test]
    fn lookups_are_not_mutations_but_outcomes_are() {
        assert!(!rest_mutates("post", "/v1/lookup"));
        assert!(rest_mutates("post", "/v1/outcomes"));
        assert!(rest_mutates("delete", "/v1/jobs/{id}"));
        assert!(!rest_mutates("get", "/v1/jobs"));
        assert!(grpc_mutates("/swoop.v1.LibraryService/ReportOutcome"));
        assert!(!grpc_mutates("/swoop.v1.LibraryService/Lookup"));
    }
}
