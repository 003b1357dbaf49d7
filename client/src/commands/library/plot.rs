//! `swoop library plot --maneuver ID --out FILE`: the explored profiles of
//! one stored maneuver (the paper's Fig. 3) as an SVG.

use crate::output::{emit, emit_json};
use crate::plot::{maneuver_figure, Explored};
use crate::remote::convert::primitive_in;
use crate::remote::Remote;
use anyhow::{Context, Result};
use serde_json::json;
use std::path::Path;
use swoop_proto::v1 as pb;

pub async fn run(remote: &Remote, id: i64, out: &Path, json: bool) -> Result<()> {
    let m = remote
        .library()
        .get_maneuver(pb::GetManeuverRequest { id })
        .await
        .map_err(|e| remote.error(e))?
        .into_inner();
    let primitives = m
        .primitives
        .iter()
        .map(|p| {
            let primitive = p
                .primitive
                .as_ref()
                .context("the server sent a primitive record without its profiles")
                .and_then(primitive_in)?;
            Ok((primitive, p.q, p.visits))
        })
        .collect::<Result<Vec<_>>>()?;
    let explored: Vec<Explored<'_>> = primitives
        .iter()
        .map(|(primitive, q, visits)| Explored {
            primitive,
            q: *q,
            visits: *visits,
        })
        .collect();
    let figure = maneuver_figure(&format!("Maneuver {} ({})", m.id, m.label), &explored);
    if let Some(parent) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).with_context(|| format!("cannot create {}", parent.display()))?;
    }
    std::fs::write(out, figure.to_svg()).with_context(|| format!("cannot write the plot {}", out.display()))?;
    if json {
        emit_json(&json!({"maneuver": m.id, "primitives": explored.len(), "plot": out}))
    } else {
        Ok(emit(&format!(
            "maneuver {}: {} explored primitives drawn to {}\n",
            m.id,
            explored.len(),
            out.display()
        ))?)
    }
}
