//! The server's messages as the CLI prints them: serialisable views (prost
//! types are not `Serialize`) and the number formats of the tables.

use serde::Serialize;
use swoop_proto::v1 as pb;

#[derive(Serialize)]
pub struct RangeView {
    pub min: Option<f64>,
    pub max: Option<f64>,
}

pub fn range(r: &Option<pb::Range>) -> RangeView {
    RangeView {
        min: r.as_ref().and_then(|r| r.min),
        max: r.as_ref().and_then(|r| r.max),
    }
}

#[derive(Serialize)]
pub struct PrimitiveView {
    pub id: i64,
    pub ordinal: u32,
    pub q: f64,
    pub visits: u64,
    pub duration_s: Option<f64>,
    pub roll_rad: Vec<f64>,
    pub pitch_rad: Vec<f64>,
    pub yaw_rate_radps: Vec<f64>,
}

pub fn primitive(p: &pb::PrimitiveRecord) -> PrimitiveView {
    let inner = p.primitive.clone().unwrap_or_default();
    PrimitiveView {
        id: p.id,
        ordinal: p.ordinal,
        q: p.q,
        visits: p.visits,
        duration_s: p.primitive.as_ref().map(|x| x.duration_s),
        roll_rad: inner.roll_rad,
        pitch_rad: inner.pitch_rad,
        yaw_rate_radps: inner.yaw_rate_radps,
    }
}

#[derive(Serialize)]
pub struct ManeuverView {
    pub id: i64,
    pub label: String,
    pub entry_speed_mps: Option<f64>,
    pub turn_angle_deg: f64,
    pub altitude_change_m: f64,
    pub nominal_duration_s: f64,
    pub job_id: Option<i64>,
    pub primitive_count: u32,
    pub best_q: Option<f64>,
    /// The state's shape control points (m, canonical frame); `show` only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub shape_m: Option<Vec<[f64; 3]>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub primitives: Option<Vec<PrimitiveView>>,
}

/// `detailed`: with the shape and the primitives (as `show` prints them).
pub fn maneuver(m: &pb::Maneuver, detailed: bool) -> ManeuverView {
    ManeuverView {
        id: m.id,
        label: m.label.clone(),
        entry_speed_mps: m.state.as_ref().map(|s| s.entry_speed_mps),
        turn_angle_deg: m.turn_angle_deg,
        altitude_change_m: m.altitude_change_m,
        nominal_duration_s: m.nominal_duration_s,
        job_id: m.job_id,
        primitive_count: m.primitive_count,
        best_q: m.best_q,
        shape_m: detailed.then(|| {
            m.state
                .as_ref()
                .map(|s| s.shape_m.iter().map(|p| [p.x, p.y, p.z]).collect())
                .unwrap_or_default()
        }),
        primitives: detailed.then(|| m.primitives.iter().map(primitive).collect()),
    }
}

/// A number with `decimals`, or `-` when absent.
pub fn num(v: Option<f64>, decimals: usize) -> String {
    v.map_or("-".to_string(), |v| format!("{v:.decimals$}"))
}

/// Bézier control values as `[a, b, c]` with 3 decimals.
pub fn profile(values: &[f64]) -> String {
    let parts: Vec<String> = values.iter().map(|v| format!("{v:.3}")).collect();
    format!("[{}]", parts.join(", "))
}
