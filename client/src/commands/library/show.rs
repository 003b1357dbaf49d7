//! `swoop library show ID`: one maneuver, its state and every primitive
//! explored for it, in exploration order.

use super::view::{maneuver, num, profile};
use crate::output::{emit, emit_json};
use crate::remote::Remote;
use crate::table::Table;
use anyhow::Result;
use std::fmt::Write;
use swoop_proto::v1 as pb;

pub async fn run(remote: &Remote, id: i64, json: bool) -> Result<()> {
    let m = remote
        .library()
        .get_maneuver(pb::GetManeuverRequest { id })
        .await
        .map_err(|e| remote.error(e))?
        .into_inner();
    let view = maneuver(&m, true);
    if json {
        return emit_json(&view);
    }
    let mut out = String::new();
    let _ = writeln!(out, "maneuver {} · {}", view.id, view.label);
    let _ = writeln!(
        out,
        "entry speed {} m/s · turn {:.1}° · altitude change {:.2} m · nominal {:.2} s · {}",
        num(view.entry_speed_mps, 2),
        view.turn_angle_deg,
        view.altitude_change_m,
        view.nominal_duration_s,
        view.job_id.map_or("imported".to_string(), |j| format!("job {j}"))
    );
    let shape: Vec<String> = view
        .shape_m
        .iter()
        .flatten()
        .map(|p| format!("({:.3}, {:.3}, {:.3})", p[0], p[1], p[2]))
        .collect();
    let _ = writeln!(out, "shape (m, canonical frame): {}", shape.join(" "));
    let primitives = view.primitives.as_deref().unwrap_or_default();
    let _ = writeln!(
        out,
        "{} primitive{}, best Q {}",
        primitives.len(),
        if primitives.len() == 1 { "" } else { "s" },
        num(view.best_q, 2)
    );
    if !primitives.is_empty() {
        let mut table = Table::new(&[
            "id",
            "ordinal",
            "q",
            "visits",
            "duration_s",
            "roll_rad",
            "pitch_rad",
            "yaw_rate_radps",
        ]);
        for p in primitives {
            table.row(vec![
                p.id.to_string(),
                p.ordinal.to_string(),
                format!("{:.2}", p.q),
                p.visits.to_string(),
                num(p.duration_s, 3),
                profile(&p.roll_rad),
                profile(&p.pitch_rad),
                profile(&p.yaw_rate_radps),
            ]);
        }
        out.push_str(&table.render());
    }
    emit(&out)?;
    Ok(())
}
