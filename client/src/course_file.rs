//! Writing the found baseline limit back into a course file, keeping the
//! rest of the file (its comments, its layout) exactly as it was.

use anyhow::{bail, Context, Result};
use std::path::{Path, PathBuf};
use swoop_core::course::{Course, BUILTIN};

/// Resolve a course argument to a writable file: a path as given, or
/// `courses/<name>.toml` under the current directory for a built-in name.
fn course_path(name_or_path: &str) -> Result<PathBuf> {
    let direct = Path::new(name_or_path);
    if direct.is_file() {
        return Ok(direct.to_path_buf());
    }
    if BUILTIN.iter().any(|(n, _)| *n == name_or_path) {
        let p = Path::new("courses").join(format!("{name_or_path}.toml"));
        if p.is_file() {
            return Ok(p);
        }
        bail!(
            "built-in course `{name_or_path}` has no file at {} here; run from the repository root or pass a path",
            p.display()
        );
    }
    bail!("no course file at {name_or_path}")
}

/// Replace (or append) the `[baseline]` table of the file.
pub fn store_baseline_limit(name_or_path: &str, speed_scale: f64, found_by: &str) -> Result<PathBuf> {
    let path = course_path(name_or_path)?;
    let text = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let updated = with_baseline_table(&text, speed_scale, found_by);
    // Refuse to write a file that would no longer load.
    Course::parse(&updated, &path.display().to_string())?;
    std::fs::write(&path, updated).with_context(|| format!("writing {}", path.display()))?;
    Ok(path)
}

fn with_baseline_table(text: &str, speed_scale: f64, found_by: &str) -> String {
    let mut out = String::new();
    let mut skipping = false;
    for line in text.lines() {
        let trimmed = line.trim_start();
        if trimmed.starts_with('[') {
            skipping = trimmed.starts_with("[baseline]");
        }
        if !skipping {
            out.push_str(line);
            out.push('\n');
        }
    }
    while out.ends_with("\n\n") {
        out.pop();
    }
    let found_by = found_by.replace('\\', "\\\\").replace('"', "\\\"");
    out.push_str(&format!(
        "\n[baseline]\nspeed_scale = {speed_scale}\nfound_by = \"{found_by}\"\n"
    ));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn replaces_an_existing_baseline_table_and_keeps_the_rest() {
        let text = "name = \"x\"\n# comment\n[baseline]\nspeed_scale = 1.0\n\n[[obstacles]]\nmin = [0, 0, 0]\n";
        let out = with_baseline_table(text, 2.5, "search");
        assert!(out.contains("# comment"));
        assert!(out.contains("[[obstacles]]\nmin = [0, 0, 0]"));
        assert_eq!(out.matches("[baseline]").count(), 1);
        assert!(out.contains("speed_scale = 2.5"));
        assert!(!out.contains("speed_scale = 1.0"));
    }
}
