//! Airframe parameters: the FPV250 of paper Table I (the default), or any
//! airframe a user describes in the same TOML format (`vehicles/*.toml`).

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use std::path::Path;

pub const STANDARD_GRAVITY_MPS2: f64 = 9.81;

/// The FPV250 file, embedded so the default airframe needs no file on disk.
pub const FPV250_TOML: &str = include_str!("../../vehicles/fpv250.toml");

#[derive(Debug, thiserror::Error)]
pub enum VehicleError {
    #[error("cannot read vehicle file {path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("malformed vehicle file {origin}: {message}")]
    Parse { origin: String, message: String },
    #[error("invalid vehicle {origin}: field `{field}`: {message}")]
    Invalid {
        origin: String,
        field: String,
        message: String,
    },
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Vehicle {
    pub name: String,
    pub mass_kg: f64,
    /// Distance from each motor to the body x and y axes (l in eq 4).
    pub arm_m: f64,
    /// Principal moments of inertia (Ixx, Iyy, Izz).
    pub inertia_kgm2: Vector3<f64>,
    pub thrust_coeff_n_s2: f64,
    pub moment_coeff_nm_s2: f64,
    pub rotor_speed_max_radps: f64,
    pub rotor_speed_min_radps: f64,
    pub motor_time_constant_s: f64,
    pub collision_radius_m: f64,
}

impl Default for Vehicle {
    fn default() -> Self {
        Self::fpv250()
    }
}

impl Vehicle {
    pub fn fpv250() -> Self {
        Self::parse(FPV250_TOML, "vehicles/fpv250.toml").expect("the shipped FPV250 file is valid")
    }

    pub fn from_file(path: &Path) -> Result<Self, VehicleError> {
        let text = std::fs::read_to_string(path).map_err(|source| VehicleError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Self::parse(&text, &path.display().to_string())
    }

    pub fn parse(text: &str, origin: &str) -> Result<Self, VehicleError> {
        let v: Vehicle = toml::from_str(text).map_err(|e| VehicleError::Parse {
            origin: origin.into(),
            message: e.message().into(),
        })?;
        v.validate(origin)?;
        Ok(v)
    }

    fn validate(&self, origin: &str) -> Result<(), VehicleError> {
        let positive = [
            ("mass_kg", self.mass_kg),
            ("arm_m", self.arm_m),
            ("inertia_kgm2[0]", self.inertia_kgm2.x),
            ("inertia_kgm2[1]", self.inertia_kgm2.y),
            ("inertia_kgm2[2]", self.inertia_kgm2.z),
            ("thrust_coeff_n_s2", self.thrust_coeff_n_s2),
            ("moment_coeff_nm_s2", self.moment_coeff_nm_s2),
            ("rotor_speed_max_radps", self.rotor_speed_max_radps),
            ("motor_time_constant_s", self.motor_time_constant_s),
            ("collision_radius_m", self.collision_radius_m),
        ];
        for (field, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(VehicleError::Invalid {
                    origin: origin.into(),
                    field: field.into(),
                    message: format!("must be a positive number, got {value}"),
                });
            }
        }
        let min = self.rotor_speed_min_radps;
        if !(min.is_finite() && min >= 0.0 && min < self.hover_rotor_speed_radps()) {
            return Err(VehicleError::Invalid {
                origin: origin.into(),
                field: "rotor_speed_min_radps".into(),
                message: format!(
                    "must be in [0, hover speed {:.0}), got {min}",
                    self.hover_rotor_speed_radps()
                ),
            });
        }
        if self.max_total_thrust_n() <= 1.2 * self.weight_n() {
            return Err(VehicleError::Invalid {
                origin: origin.into(),
                field: "rotor_speed_max_radps".into(),
                message: "four rotors at max speed must lift at least 1.2x the weight".into(),
            });
        }
        Ok(())
    }

    pub fn weight_n(&self) -> f64 {
        self.mass_kg * STANDARD_GRAVITY_MPS2
    }

    /// Ω at which four equal rotors carry the weight: sqrt(m g / 4 k_t).
    pub fn hover_rotor_speed_radps(&self) -> f64 {
        (self.weight_n() / (4.0 * self.thrust_coeff_n_s2)).sqrt()
    }

    pub fn max_total_thrust_n(&self) -> f64 {
        4.0 * self.thrust_coeff_n_s2 * self.rotor_speed_max_radps.powi(2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fpv250_matches_table_one() {
        let v = Vehicle::fpv250();
        assert_eq!(v.mass_kg, 0.414);
        assert_eq!(v.arm_m, 0.0884);
        assert_eq!(v.inertia_kgm2, Vector3::new(0.0015, 0.0015, 0.0028));
        assert_eq!(v.thrust_coeff_n_s2, 7.47e-7);
        assert_eq!(v.moment_coeff_nm_s2, 4.48e-9);
        assert!((v.hover_rotor_speed_radps() - 1165.8).abs() < 0.1);
    }

    #[test]
    fn bad_fields_are_named() {
        let text = FPV250_TOML.replace("mass_kg = 0.414", "mass_kg = -1.0");
        let e = Vehicle::parse(&text, "v.toml").unwrap_err().to_string();
        assert!(e.contains("`mass_kg`"), "{e}");
        let e = Vehicle::parse("name = 1", "v.toml").unwrap_err().to_string();
        assert!(e.contains("malformed vehicle file v.toml"), "{e}");
    }
}
