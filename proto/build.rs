//! Compile swoop/v1/*.proto with protox (a protobuf compiler in Rust), so a
//! fresh machine needs no system `protoc`. The descriptor set is also kept
//! for the server's gRPC reflection service.

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let files = [
        "swoop/v1/types.proto",
        "swoop/v1/library.proto",
        "swoop/v1/planner.proto",
        "swoop/v1/training.proto",
    ];
    for f in files {
        println!("cargo:rerun-if-changed={f}");
    }
    let descriptors = protox::compile(files, ["."])?;
    let out = std::path::PathBuf::from(std::env::var("OUT_DIR")?);
    std::fs::write(
        out.join("swoop_descriptor.bin"),
        prost::Message::encode_to_vec(&descriptors),
    )?;
    // The file's chunks as `bytes::Bytes`: handed from the server's chunk
    // buffers to the transport, and from the transport to the client's
    // file, without a copy of each megabyte.
    tonic_prost_build::configure()
        .bytes(".swoop.v1.LibraryChunk.data")
        .bytes(".swoop.v1.ImportLibraryChunk.data")
        .compile_fds(descriptors)?;
    Ok(())
}
