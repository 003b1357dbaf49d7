//! The per-physics-step record of a flight (`swoop fly --trace`), as CSV.

use super::pilot::Authority;
use crate::dynamics::State;
use nalgebra::{Vector3, Vector4};

/// One physics step of the trace (`swoop fly --trace`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraceRow {
    pub t_s: f64,
    pub state: State,
    pub rotor_cmd_radps: Vector4<f64>,
    pub reference_m: Vector3<f64>,
    pub authority: Authority,
    /// Distance to the nominal path at the last control update.
    pub deviation_m: f64,
}

impl TraceRow {
    pub const CSV_HEADER: &'static str = "t_s,x_m,y_m,z_m,vx_mps,vy_mps,vz_mps,qw,qx,qy,qz,wx_radps,wy_radps,wz_radps,\
w1_cmd_radps,w2_cmd_radps,w3_cmd_radps,w4_cmd_radps,w1_radps,w2_radps,w3_radps,w4_radps,x_ref_m,y_ref_m,z_ref_m,authority,deviation_m";

    pub fn csv_line(&self) -> String {
        let s = &self.state;
        let q = s.attitude.quaternion();
        let mut out = format!("{:.4}", self.t_s);
        let values = [
            s.position_m.x,
            s.position_m.y,
            s.position_m.z,
            s.velocity_mps.x,
            s.velocity_mps.y,
            s.velocity_mps.z,
            q.w,
            q.i,
            q.j,
            q.k,
            s.body_rate_radps.x,
            s.body_rate_radps.y,
            s.body_rate_radps.z,
        ];
        for v in values
            .iter()
            .chain(self.rotor_cmd_radps.iter())
            .chain(s.rotor_radps.iter())
            .chain(self.reference_m.iter())
        {
            out.push_str(&format!(",{v:.6}"));
        }
        out.push(',');
        out.push_str(self.authority.as_str());
        out.push_str(&format!(",{:.6}", self.deviation_m));
        out
    }
}
