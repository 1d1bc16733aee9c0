//! Units (MODEL.md "Units"; paper §2.6 and §3.1.2): the dimensionless system and its SI
//! reading for a given material.
//!
//! Length unit R (mean radius), mass unit M = ρ_s·(4/3)πR³ with the sphere density
//! ρ_s = ρ/packing, stiffness K = 2RE (eq. 22), time T = sqrt(M/K) (eq. 12).

use serde::{Deserialize, Serialize};

/// The material and, optionally, SI inputs that override the dimensionless values.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Units {
    /// Mean sphere radius R in metres, for the SI reading of lengths and times (optional).
    pub radius_m: Option<f64>,
    /// Young modulus E in Pa (SUPRASIL 312: 7.25e10).
    pub young_modulus: f64,
    /// Bulk density ρ in kg/m³ (SUPRASIL 312: 2201).
    pub density: f64,
    /// Volume fraction used to get the sphere density ρ_s = ρ/packing (paper: 0.65).
    pub packing: f64,
    /// Tensile yield stress σ_y in Pa (SUPRASIL 312: 50e6).
    pub yield_stress: f64,
    /// SI input: pressure in Pa; when set, replaces `abrade.pressure` by P/(2E) (eq. 23).
    pub pressure_pa: Option<f64>,
    /// SI input: tool speed in m/s; when set, replaces `abrade.velocity` (eq. 24).
    pub velocity_m_s: Option<f64>,
    /// SI input: when true, `joint.yield_force` is set to 2σ_y/E (eq. 26).
    pub yield_from_stress: bool,
}

impl Default for Units {
    fn default() -> Self {
        Units {
            radius_m: None,
            young_modulus: 7.25e10,
            density: 2201.0,
            packing: 0.65,
            yield_stress: 50e6,
            pressure_pa: None,
            velocity_m_s: None,
            yield_from_stress: false,
        }
    }
}

impl Units {
    /// Sphere density ρ_s = ρ/packing.
    pub fn sphere_density(&self) -> f64 {
        self.density / self.packing
    }

    /// P̄ = P/(2E) (eq. 23).
    pub fn pressure_to_dimless(&self, p_pa: f64) -> f64 {
        p_pa / (2.0 * self.young_modulus)
    }

    /// P = 2E·P̄.
    pub fn pressure_to_si(&self, p: f64) -> f64 {
        p * 2.0 * self.young_modulus
    }

    /// V̄ = V·sqrt(2π/3)·sqrt(ρ_s/E) (eq. 24).
    pub fn velocity_to_dimless(&self, v_m_s: f64) -> f64 {
        v_m_s * (2.0 * std::f64::consts::PI / 3.0).sqrt() * (self.sphere_density() / self.young_modulus).sqrt()
    }

    /// V = V̄ / (sqrt(2π/3)·sqrt(ρ_s/E)).
    pub fn velocity_to_si(&self, v: f64) -> f64 {
        v / self.velocity_to_dimless(1.0)
    }

    /// F̄_y = 2σ_y/E (eq. 26).
    pub fn yield_force(&self) -> f64 {
        2.0 * self.yield_stress / self.young_modulus
    }

    /// The time unit T = R·sqrt((2π/3)·ρ_s/E) in seconds, when R is known.
    pub fn time_unit_s(&self) -> Option<f64> {
        self.radius_m
            .map(|r| r * (2.0 * std::f64::consts::PI / 3.0 * self.sphere_density() / self.young_modulus).sqrt())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn papers_dimensionless_values() {
        let u = Units::default();
        // §3.1.3: 1 kPa → 7e-9, 1 MPa → 7e-6, 1 m/s → 3e-4, F_y = 1.38e-3.
        assert!((u.pressure_to_dimless(1e3) / 6.9e-9 - 1.0).abs() < 0.01);
        assert!((u.pressure_to_dimless(1e6) / 6.9e-6 - 1.0).abs() < 0.01);
        assert!((u.velocity_to_dimless(1.0) - 3.13e-4).abs() < 1e-6);
        assert!((u.yield_force() - 1.379e-3).abs() < 1e-6);
        assert!((u.velocity_to_si(u.velocity_to_dimless(2.5)) - 2.5).abs() < 1e-12);
    }
}
