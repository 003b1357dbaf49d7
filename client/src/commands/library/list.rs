//! `swoop library ls`: stored maneuvers filtered by entry speed, turn angle,
//! altitude change and job, paging through the server's list.

use super::view::{maneuver, num, ManeuverView};
use crate::args::ListArgs;
use crate::output::{emit, emit_json};
use crate::remote::Remote;
use crate::table::Table;
use anyhow::Result;
use serde::Serialize;
use swoop_proto::v1 as pb;

/// The server's largest page.
const PAGE_SIZE: usize = 1000;

#[derive(Serialize)]
struct ListView {
    server: String,
    maneuvers: Vec<ManeuverView>,
    /// More maneuvers match than `--limit` let through.
    truncated: bool,
}

fn range(min: Option<f64>, max: Option<f64>) -> Option<pb::Range> {
    (min.is_some() || max.is_some()).then_some(pb::Range { min, max })
}

pub async fn run(remote: &Remote, args: &ListArgs, json: bool) -> Result<()> {
    let limit = if args.limit == 0 { usize::MAX } else { args.limit };
    let mut client = remote.library();
    let mut found: Vec<pb::Maneuver> = Vec::new();
    let mut token = String::new();
    let truncated = loop {
        let page_size = PAGE_SIZE.min(limit - found.len()) as u32;
        let page = client
            .list_maneuvers(pb::ListManeuversRequest {
                page_size,
                page_token: token,
                entry_speed_mps: range(args.min_speed, args.max_speed),
                turn_angle_deg: range(args.min_angle, args.max_angle),
                altitude_change_m: range(args.min_climb, args.max_climb),
                job_id: args.job,
            })
            .await
            .map_err(|e| remote.error(e))?
            .into_inner();
        found.extend(page.maneuvers);
        if page.next_page_token.is_empty() {
            break false;
        }
        if found.len() >= limit {
            break true;
        }
        token = page.next_page_token;
    };
    found.truncate(limit);
    let view = ListView {
        server: remote.url().to_string(),
        maneuvers: found.iter().map(|m| maneuver(m, false)).collect(),
        truncated,
    };
    if json {
        return emit_json(&view);
    }
    let mut table = Table::new(&[
        "id",
        "label",
        "entry_mps",
        "angle_deg",
        "dz_m",
        "nominal_s",
        "primitives",
        "best_q",
        "job",
    ]);
    for m in &view.maneuvers {
        table.row(vec![
            m.id.to_string(),
            m.label.clone(),
            num(m.entry_speed_mps, 2),
            format!("{:.1}", m.turn_angle_deg),
            format!("{:.2}", m.altitude_change_m),
            format!("{:.2}", m.nominal_duration_s),
            m.primitive_count.to_string(),
            num(m.best_q, 2),
            m.job_id.map_or("-".to_string(), |j| j.to_string()),
        ]);
    }
    let n = view.maneuvers.len();
    let mut out = if n == 0 { String::new() } else { table.render() };
    out.push_str(&format!(
        "{n} maneuver{}{}\n",
        if n == 1 { "" } else { "s" },
        if truncated {
            " shown; more match (raise --limit, 0 for all)"
        } else {
            ""
        }
    ));
    emit(&out)?;
    Ok(())
}
