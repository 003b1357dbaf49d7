//! swoop-server: the planning service. One application layer (`app`) over
//! the SQLite store (`store`), the in-memory state index (`index`) and the
//! training workers (`training`); gRPC (`grpc`) and REST (`rest`) are thin
//! adapters over it that map errors once each.

pub mod app;
pub mod auth;
pub mod config;
pub mod grpc;
pub mod index;
pub mod limits;
pub mod metrics;
pub mod model;
pub mod net;
pub mod rest;
pub mod server;
pub mod store;
pub mod training;
