//! Plots of flights, maneuvers and fleets as SVG: axes with units, legends,
//! the agent's authority shaded. Written here, with no plotting or font
//! library: the viewer draws the text.

pub mod axis;
pub mod chart;
pub mod fleet;

pub mod flight;
pub mod maneuver;
pub mod svg;

pub use chart::Figure;

pub use fleet::{fleet_figure, VehicleTimes};
pub use flight::{flight_figure, Flown};
pub use maneuver::{maneuver_figure, Explored};

use anyhow::{Context, Result};
use std::path::{Path, PathBuf};

/// Write `figure` to `dir/name`, creating `dir`; returns the path written.
pub fn write(dir: &Path, name: &str, figure: &Figure) -> Result<PathBuf> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create the plot directory {}", dir.display()))?;
    let path = dir.join(name);
    std::fs::write(&path, figure.to_svg()).with_context(|| format!("cannot write the plot {}", path.display()))?;
    Ok(path)
}
