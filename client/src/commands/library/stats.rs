//! `swoop library stats`: what the server holds, in counts and ranges.

use super::view::{num, range, RangeView};
use crate::output::{emit, emit_json};
use crate::remote::Remote;
use anyhow::Result;
use serde::Serialize;
use std::fmt::Write;
use swoop_proto::v1 as pb;

#[derive(Serialize)]
struct StatsView {
    server: String,
    maneuvers: u64,
    primitives: u64,
    confident_maneuvers: u64,
    total_visits: u64,
    entry_speed_mps: RangeView,
    turn_angle_deg: RangeView,
    altitude_change_m: RangeView,
    index_maneuvers: u64,
}

pub async fn run(remote: &Remote, json: bool) -> Result<()> {
    let s = remote
        .library()
        .get_stats(pb::GetStatsRequest {})
        .await
        .map_err(|e| remote.error(e))?
        .into_inner();
    let view = StatsView {
        server: remote.url().to_string(),
        maneuvers: s.maneuvers,
        primitives: s.primitives,
        confident_maneuvers: s.confident_maneuvers,
        total_visits: s.total_visits,
        entry_speed_mps: range(&s.entry_speed_mps),
        turn_angle_deg: range(&s.turn_angle_deg),
        altitude_change_m: range(&s.altitude_change_m),
        index_maneuvers: s.index_maneuvers,
    };
    if json {
        return emit_json(&view);
    }
    let mut out = String::new();
    let span = |r: &RangeView, decimals| format!("{} .. {}", num(r.min, decimals), num(r.max, decimals));
    let _ = writeln!(out, "library at {}", view.server);
    let _ = writeln!(
        out,
        "maneuvers            {} ({} with a positive-Q primitive, {} in the index)",
        view.maneuvers, view.confident_maneuvers, view.index_maneuvers
    );
    let _ = writeln!(out, "primitives           {}", view.primitives);
    let _ = writeln!(out, "visits               {}", view.total_visits);
    let _ = writeln!(out, "entry speed (m/s)    {}", span(&view.entry_speed_mps, 2));
    let _ = writeln!(out, "turn angle (deg)     {}", span(&view.turn_angle_deg, 1));
    let _ = writeln!(out, "altitude change (m)  {}", span(&view.altitude_change_m, 2));
    emit(&out)?;
    Ok(())
}
