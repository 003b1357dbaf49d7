//! The OpenAPI 3.1 document of the REST API, kept beside the routes (a test
//! checks that every route is in it).

pub const DOCUMENT: &str = include_str!("openapi.json");
