//! Ctrl-C for remote commands. Once a process listens for SIGINT the default
//! "terminate" is gone for good, so one handler, installed once, ends the
//! process itself: it says what is left running (a job being watched keeps
//! running on the server; Ctrl-C never cancels it), removes registered
//! temporary files, and exits with 130 as a shell expects.

use std::path::PathBuf;
use std::sync::{Mutex, Once};

static INSTALL: Once = Once::new();
static NOTE: Mutex<Option<String>> = Mutex::new(None);
static CLEANUP: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

/// Listen for Ctrl-C on `handle`'s runtime (idempotent).
pub fn install(handle: &tokio::runtime::Handle) {
    INSTALL.call_once(|| {
        handle.spawn(async {
            if tokio::signal::ctrl_c().await.is_err() {
                return;
            }
            let note = NOTE.lock().ok().and_then(|n| n.clone());
            eprintln!(
                "\nswoop: interrupted{}",
                note.map(|n| format!("; {n}")).unwrap_or_default()
            );
            if let Ok(paths) = CLEANUP.lock() {
                for p in paths.iter() {
                    let _ = std::fs::remove_dir_all(p).or_else(|_| std::fs::remove_file(p));
                }
            }
            std::process::exit(130);
        });
    });
}

/// What to tell the user if interrupted now (`None`: nothing special).
pub fn set_note(note: Option<String>) {
    if let Ok(mut n) = NOTE.lock() {
        *n = note;
    }
}

/// Remove this file or directory if the process is interrupted.
#[cfg(feature = "demo")]
pub fn remove_on_interrupt(path: PathBuf) {
    if let Ok(mut c) = CLEANUP.lock() {
        c.push(path);
    }
}
