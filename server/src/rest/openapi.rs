//! The OpenAPI 3.1 document of the REST API, kept beside the routes (a test
//! checks that every route is in it).

pub const DOCUMENT: &str = include_str!("openapi.json");

#[cfg(test)]
mod tests {
    use super::DOCUMENT;
    use serde_json::Value;
    use std::collections::{BTreeMap, BTreeSet};

    const METHODS: [&str; 8] = ["get", "put", "post", "delete", "options", "head", "patch", "trace"];

    fn document() -> Value {
        serde_json::from_str(DOCUMENT).expect("openapi.json is not valid JSON")
    }

    fn paths(doc: &Value) -> &serde_json::Map<String, Value> {
        doc["paths"].as_object().expect("`paths` is an object")
    }

    /// Every (method, operation) of the document.
    fn operations(doc: &Value) -> Vec<(String, String, &Value)> {
        let mut out = Vec::new();
        for (path, item) in paths(doc) {
            let item = item
                .as_object()
                .unwrap_or_else(|| panic!("path item {path} is not an object"));
            for (key, op) in item {
                if METHODS.contains(&key.as_str()) {
                    out.push((key.clone(), path.clone(), op));
                }
            }
        }
        out
    }

    /// Every `$ref` string anywhere in `v`.
    fn refs<'a>(v: &'a Value, out: &mut Vec<&'a str>) {
        match v {
            Value::Object(map) => {
                for (k, v) in map {
                    match (k.as_str(), v) {
                        ("$ref", Value::String(r)) => out.push(r),
                        _ => refs(v, out),
                    }
                }
            }
            Value::Array(items) => items.iter().for_each(|v| refs(v, out)),
            _ => {}
        }
    }

    /// Resolve a local JSON pointer (`#/components/schemas/X`).
    fn resolve<'a>(doc: &'a Value, reference: &str) -> Option<&'a Value> {
        let pointer = reference.strip_prefix('#')?;
        let pointer = pointer.replace("~1", "/").replace("~0", "~");
        doc.pointer(&pointer)
    }

    #[test]
    fn document_is_json_and_openapi_3_1() {
        let doc = document();
        let version = doc["openapi"].as_str().expect("`openapi` is a string");
        assert!(version.starts_with("3.1."), "openapi version {version} is not 3.1.x");
        assert!(doc["info"]["title"].is_string() && doc["info"]["version"].is_string());
        assert!(doc["paths"].is_object() && doc["components"]["schemas"].is_object());
    }

    #[test]
    fn every_route_is_documented_with_its_method() {
        let doc = document();
        let paths = paths(&doc);
        for (method, path) in super::super::ROUTES {
            let item = paths
                .get(*path)
                .unwrap_or_else(|| panic!("route {path} is missing from openapi.json"));
            assert!(
                item.get(*method).is_some_and(Value::is_object),
                "route {} {path} is missing its `{method}` operation",
                method.to_uppercase()
            );
        }
    }

    #[test]
    fn every_documented_operation_is_a_route() {
        let doc = document();
        let routes: BTreeSet<(&str, &str)> = super::super::ROUTES.iter().copied().collect();
        for (method, path, _) in operations(&doc) {
            assert!(
                routes.contains(&(method.as_str(), path.as_str())),
                "openapi.json documents {} {path}, which is not in ROUTES",
                method.to_uppercase()
            );
        }
        let route_paths: BTreeSet<&str> = routes.iter().map(|(_, p)| *p).collect();
        for path in paths(&doc).keys() {
            assert!(route_paths.contains(path.as_str()), "stale path {path} in openapi.json");
        }
    }

    #[test]
    fn every_ref_resolves() {
        let doc = document();
        let mut all = Vec::new();
        refs(&doc, &mut all);
        assert!(!all.is_empty());
        for r in all {
            assert!(r.starts_with("#/components/"), "$ref {r} is not a local component");
            assert!(resolve(&doc, r).is_some(), "$ref {r} does not resolve");
        }
    }

    #[test]
    fn operation_ids_are_unique_and_present() {
        let doc = document();
        let mut seen: BTreeMap<String, String> = BTreeMap::new();
        for (method, path, op) in operations(&doc) {
            let here = format!("{} {path}", method.to_uppercase());
            let id = op["operationId"]
                .as_str()
                .unwrap_or_else(|| panic!("{here} has no operationId"));
            assert!(op["summary"].is_string(), "{here} has no summary");
            assert!(op["responses"].is_object(), "{here} has no responses");
            if let Some(other) = seen.insert(id.to_string(), here.clone()) {
                panic!("operationId {id} is used by both {other} and {here}");
            }
        }
    }

    #[test]
    fn path_parameters_are_declared() {
        let doc = document();
        for (method, path, op) in operations(&doc) {
            let templated: BTreeSet<&str> = path
                .split('/')
                .filter_map(|s| s.strip_prefix('{').and_then(|s| s.strip_suffix('}')))
                .collect();
            let declared: BTreeSet<&str> = op["parameters"]
                .as_array()
                .map(|ps| {
                    ps.iter()
                        .map(|p| match p["$ref"].as_str() {
                            Some(r) => resolve(&doc, r).expect("parameter $ref resolves"),
                            None => p,
                        })
                        .filter(|p| p["in"] == "path")
                        .filter_map(|p| p["name"].as_str())
                        .collect()
                })
                .unwrap_or_default();
            assert_eq!(templated, declared, "{} {path}: path parameters", method.to_uppercase());
        }
    }
}
