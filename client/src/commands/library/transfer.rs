//! `swoop library export FILE` / `import FILE`: the whole library as the
//! portable swoop-library file, byte for byte as the server writes it.

use crate::output::{emit, emit_json};
use crate::remote::Remote;
use anyhow::{Context, Result};
use serde::Serialize;
use std::path::Path;
use swoop_core::library::Library;
use swoop_proto::v1 as pb;

#[derive(Serialize)]
struct ExportView {
    server: String,
    file: String,
    bytes: usize,
    maneuvers: usize,
    primitives: usize,
}

#[derive(Serialize)]
struct ImportView {
    server: String,
    file: String,
    replace: bool,
    /// Maneuvers stored (the file's, less duplicates).
    maneuvers: u64,
    /// Primitives stored with them.
    primitives: u64,
    /// Maneuvers skipped because the library already held their state.
    duplicates: u64,
    maneuver_ids: Vec<i64>,
}

pub async fn export(remote: &Remote, file: &Path, json: bool) -> Result<()> {
    let text = remote
        .library()
        .export_library(pb::ExportLibraryRequest {})
        .await
        .map_err(|e| remote.error(e))?
        .into_inner()
        .library_json;
    // Counted from the file itself; it also checks what the server sent loads.
    let library = Library::from_json(&text, &format!("exported by {}", remote.url()))?;
    std::fs::write(file, &text).with_context(|| format!("cannot write library {}", file.display()))?;
    let view = ExportView {
        server: remote.url().to_string(),
        file: file.display().to_string(),
        bytes: text.len(),
        maneuvers: library.maneuvers.len(),
        primitives: library.primitive_count(),
    };
    if json {
        return emit_json(&view);
    }
    emit(&format!(
        "exported {} maneuvers ({} primitives, {} bytes) from {} to {}\n",
        view.maneuvers, view.primitives, view.bytes, view.server, view.file
    ))?;
    Ok(())
}

pub async fn import(remote: &Remote, file: &Path, replace: bool, json: bool) -> Result<()> {
    let text = std::fs::read_to_string(file).with_context(|| format!("cannot read library {}", file.display()))?;
    // Checked here first, so a bad file gets the same message as everywhere else.
    Library::from_json(&text, &file.display().to_string())?;
    let answer = remote
        .library()
        .import_library(pb::ImportLibraryRequest {
            library_json: text,
            replace,
        })
        .await
        .map_err(|e| remote.error(e))?
        .into_inner();
    let view = ImportView {
        server: remote.url().to_string(),
        file: file.display().to_string(),
        replace,
        maneuvers: answer.maneuvers,
        primitives: answer.primitives,
        duplicates: answer.duplicates,
        maneuver_ids: answer.maneuver_ids,
    };
    if json {
        return emit_json(&view);
    }
    let ids = match (view.maneuver_ids.first(), view.maneuver_ids.last()) {
        (Some(a), Some(b)) if a != b => format!(" (ids {a}..{b})"),
        (Some(a), _) => format!(" (id {a})"),
        _ => String::new(),
    };
    let duplicates = match view.duplicates {
        0 => String::new(),
        n => format!("; {n} maneuvers skipped, the library already held them"),
    };
    emit(&format!(
        "imported {} maneuvers{ids} with {} primitives from {} into {}{}{duplicates}\n",
        view.maneuvers,
        view.primitives,
        view.file,
        view.server,
        if replace { ", replacing the library" } else { "" }
    ))?;
    Ok(())
}
