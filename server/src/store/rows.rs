//! Rows ↔ records. Shapes and profiles are JSON text written with
//! round-trip float formatting, so they read back bit-identical.

use super::{numbers, StoreError, StoreResult};
use crate::model::{JobRecord, JobSpec, JobState, PrimitiveRecord};
use sqlx::sqlite::SqliteRow;
use sqlx::Row;
use swoop_core::maneuver::{ManeuverState, SHAPE_POINTS};
use swoop_core::primitive::{Primitive, Profile};
use swoop_core::Vector3;

pub fn shape_to_text(shape: &[Vector3<f64>; SHAPE_POINTS]) -> String {
    let mut text = Vec::new();
    write_shape(&mut text, shape);
    String::from_utf8(text).expect("the columns' text is ASCII digits and punctuation")
}

/// [`shape_to_text`] appended to `out`: an import writes a batch's columns
/// into one buffer instead of a string each.
pub fn write_shape(out: &mut Vec<u8>, shape: &[Vector3<f64>; SHAPE_POINTS]) {
    out.push(b'[');
    for (i, p) in shape.iter().enumerate() {
        if i > 0 {
            out.push(b',');
        }
        write_values(out, &[p.x, p.y, p.z]);
    }
    out.push(b']');
}

/// `[v,…]` as serde_json writes a list of doubles: each in its shortest
/// round-trip digits (zmij, as serde_json prints them), `null` if not
/// finite; written here without serde's machinery, the same bytes (tested).
fn write_values(out: &mut Vec<u8>, values: &[f64]) {
    let mut digits = zmij::Buffer::new();
    out.push(b'[');
    for (i, &v) in values.iter().enumerate() {
        if i > 0 {
            out.push(b',');
        }
        if v.is_finite() {
            out.extend_from_slice(digits.format_finite(v).as_bytes());
        } else {
            out.extend_from_slice(b"null");
        }
    }
    out.push(b']');
}

pub fn shape_from_text(text: &str) -> StoreResult<[Vector3<f64>; SHAPE_POINTS]> {
    let flat: Vec<[f64; 3]> =
        serde_json::from_str(text).map_err(|e| StoreError::Corrupt(format!("maneuver shape `{text}`: {e}")))?;
    if flat.len() != SHAPE_POINTS {
        return Err(StoreError::Corrupt(format!(
            "maneuver shape has {} points, not {SHAPE_POINTS}",
            flat.len()
        )));
    }
    let mut shape = [Vector3::zeros(); SHAPE_POINTS];
    for (s, p) in shape.iter_mut().zip(flat) {
        *s = Vector3::new(p[0], p[1], p[2]);
    }
    Ok(shape)
}

/// [`shape_from_text`] on a column's bytes, without the intermediate list.
pub fn shape_from_bytes(text: &[u8]) -> StoreResult<[Vector3<f64>; SHAPE_POINTS]> {
    if let Some(flat) = numbers::triples::<SHAPE_POINTS>(text) {
        return Ok(flat.map(|p| Vector3::new(p[0], p[1], p[2])));
    }
    match serde_json::from_slice::<[[f64; 3]; SHAPE_POINTS]>(text) {
        Ok(flat) => Ok(flat.map(|p| Vector3::new(p[0], p[1], p[2]))),
        // The slow path's message says what is wrong.
        Err(_) => shape_from_text(&String::from_utf8_lossy(text)),
    }
}

pub fn profile_to_text(p: &Profile) -> String {
    let mut text = Vec::new();
    write_profile(&mut text, p);
    String::from_utf8(text).expect("the columns' text is ASCII digits and punctuation")
}

/// [`profile_to_text`] appended to `out`.
pub fn write_profile(out: &mut Vec<u8>, p: &Profile) {
    write_values(out, &p.0);
}

fn profile_from_text(text: &str) -> StoreResult<Profile> {
    profile_from_bytes(text.as_bytes())
}

/// A profile from a column's bytes.
pub fn profile_from_bytes(text: &[u8]) -> StoreResult<Profile> {
    if let Some(values) = numbers::flat(text) {
        return Ok(Profile(values));
    }
    serde_json::from_slice(text)
        .map(Profile)
        .map_err(|e| StoreError::Corrupt(format!("primitive profile `{}`: {e}", String::from_utf8_lossy(text))))
}

pub fn state_of(row: &SqliteRow) -> StoreResult<ManeuverState> {
    Ok(ManeuverState {
        entry_speed_mps: row.try_get("entry_speed_mps")?,
        shape_m: shape_from_text(row.try_get::<&str, _>("shape_m")?)?,
    })
}

pub fn primitive_of(row: &SqliteRow) -> StoreResult<PrimitiveRecord> {
    Ok(PrimitiveRecord {
        id: row.try_get("id")?,
        maneuver_id: row.try_get("maneuver_id")?,
        ordinal: row.try_get::<i64, _>("ordinal")? as u32,
        primitive: Primitive {
            duration_s: row.try_get("duration_s")?,
            roll_rad: profile_from_text(row.try_get("roll_rad")?)?,
            pitch_rad: profile_from_text(row.try_get("pitch_rad")?)?,
            yaw_rate_radps: profile_from_text(row.try_get("yaw_rate_radps")?)?,
        },
        q: row.try_get("q")?,
        visits: row.try_get::<i64, _>("visits")? as u64,
    })
}

pub fn job_of(row: &SqliteRow) -> StoreResult<JobRecord> {
    let spec: &str = row.try_get("spec")?;
    let state: &str = row.try_get("state")?;
    Ok(JobRecord {
        id: row.try_get("id")?,
        state: JobState::parse(state).ok_or_else(|| StoreError::Corrupt(format!("job state `{state}`")))?,
        spec: serde_json::from_str::<JobSpec>(spec)
            .map_err(|e| StoreError::Corrupt(format!("job spec `{spec}`: {e}")))?,
        maneuvers_total: row.try_get::<i64, _>("maneuvers_total")? as u32,
        maneuvers_done: row.try_get::<i64, _>("maneuvers_done")? as u32,
        episodes_total: row.try_get::<i64, _>("episodes_total")? as u64,
        episodes_done: row.try_get::<i64, _>("episodes_done")? as u64,
        primitives_written: row.try_get::<i64, _>("primitives_written")? as u64,
        error: row.try_get("error")?,
        created_at: row.try_get("created_at")?,
        started_at: row.try_get("started_at")?,
        finished_at: row.try_get("finished_at")?,
        attempts: row.try_get::<i64, _>("attempts")? as u32,
        cancel_requested: row.try_get::<i64, _>("cancel_requested")? != 0,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The columns' text is what the store always wrote: serde_json of a
    /// list of points and of a list of values, doubles round-trip.
    #[test]
    fn shapes_and_profiles_are_written_as_the_store_always_wrote_them() {
        let odd = [
            0.0,
            -0.0,
            1.0,
            -2.5e-300,
            1e300,
            0.1 + 0.2,
            f64::MIN_POSITIVE,
            123456789.0,
        ];
        let shape: [Vector3<f64>; SHAPE_POINTS] = std::array::from_fn(|i| {
            Vector3::new(odd[i % odd.len()], odd[(i + 3) % odd.len()], odd[(i + 5) % odd.len()])
        });
        let listed: Vec<[f64; 3]> = shape.iter().map(|p| [p.x, p.y, p.z]).collect();
        assert_eq!(shape_to_text(&shape), serde_json::to_string(&listed).unwrap());
        let profile = Profile(odd.to_vec());
        assert_eq!(profile_to_text(&profile), serde_json::to_string(&odd.to_vec()).unwrap());
        let mut both = Vec::new();
        write_shape(&mut both, &shape);
        write_profile(&mut both, &profile);
        assert_eq!(
            String::from_utf8(both).unwrap(),
            shape_to_text(&shape) + &profile_to_text(&profile)
        );
        assert_eq!(shape_from_text(&shape_to_text(&shape)).unwrap(), shape);
        // Doubles of every bit pattern, non-finite ones included, and profiles of any length.
        let mut bits = 0x9E37_79B9_7F4A_7C15u64;
        let mut next = || {
            bits ^= bits << 13;
            bits ^= bits >> 7;
            bits ^= bits << 17;
            f64::from_bits(bits)
        };
        for len in 0..2000 {
            let profile = Profile((0..len % 7).map(|_| next()).collect());
            assert_eq!(profile_to_text(&profile), serde_json::to_string(&profile.0).unwrap());
            let shape: [Vector3<f64>; SHAPE_POINTS] = std::array::from_fn(|_| Vector3::new(next(), next(), next()));
            let listed: Vec<[f64; 3]> = shape.iter().map(|p| [p.x, p.y, p.z]).collect();
            assert_eq!(shape_to_text(&shape), serde_json::to_string(&listed).unwrap());
        }
        let odd = Profile(vec![
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::MAX,
            -f64::MIN_POSITIVE / 2.0,
        ]);
        assert_eq!(profile_to_text(&odd), serde_json::to_string(&odd.0).unwrap());
    }
}
