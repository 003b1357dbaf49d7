//! swoop's gRPC API, generated from `swoop/v1/*.proto` (see the files for
//! the documentation of every message and call), and the conversions
//! between its messages and swoop's core types that both sides share.

pub mod convert;

pub mod v1 {
    #![allow(clippy::all, missing_docs)]
    tonic::include_proto!("swoop.v1");
}

/// The encoded `FileDescriptorSet` of the API, for gRPC reflection.
pub const FILE_DESCRIPTOR_SET: &[u8] = tonic::include_file_descriptor_set!("swoop_descriptor");
