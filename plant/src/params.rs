//! Vehicle parameters (Table 3.1).

use serde::{Deserialize, Serialize};

/// Parameters of the simplified 3-DOF model [2.10], [2.11] and the actuator limits of Table 3.1.
///
/// ```toml
/// [vehicle]
/// mass = [200.0, 250.0, 80.0]      # m_u, m_v [kg], m_r [kg m²]   (M, [2.10])
/// damping = [170.0, 100.0, 50.0]   # d_u, d_v [N s/m], d_r [N m s] (D, [2.11])
/// tau_max = [400.0, 400.0, 100.0]  # |τ_u|, |τ_v| [N], |τ_r| [N m]
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleParams {
    /// Total mass and inertia m_u, m_v, m_r (rigid body plus added mass).
    pub mass: [f64; 3],
    /// Linear drag d_u, d_v, d_r.
    pub damping: [f64; 3],
    /// Saturation limits of τ_u, τ_v, τ_r (symmetric).
    pub tau_max: [f64; 3],
}

impl Default for VehicleParams {
    /// Table 3.1.
    fn default() -> Self {
        Self { mass: [200.0, 250.0, 80.0], damping: [170.0, 100.0, 50.0], tau_max: [400.0, 400.0, 100.0] }
    }
}

impl VehicleParams {
    /// Checks every parameter is finite and positive; the error names the field.
    pub fn validate(&self) -> Result<(), crate::FieldError> {
        for (name, v) in
            [("vehicle.mass", &self.mass), ("vehicle.damping", &self.damping), ("vehicle.tau_max", &self.tau_max)]
        {
            for (i, x) in v.iter().enumerate() {
                if !x.is_finite() || *x <= 0.0 {
                    return Err(crate::FieldError::new(
                        format!("{name}[{i}]"),
                        format!("= {x}: must be a finite number > 0"),
                    ));
                }
            }
        }
        Ok(())
    }

    /// Clamps `tau` to the actuator limits.
    pub fn saturate(&self, tau: &crate::Input) -> crate::Input {
        crate::Input::new(
            tau[0].clamp(-self.tau_max[0], self.tau_max[0]),
            tau[1].clamp(-self.tau_max[1], self.tau_max[1]),
            tau[2].clamp(-self.tau_max[2], self.tau_max[2]),
        )
    }
}
