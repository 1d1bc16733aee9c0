//! The two walls of §2.2: the upper wall (one vertical degree of freedom, pushed by −P̄·A,
//! carrying the rigid top layer of the first body) and the tool (kinematic, along +x).

/// Wall state (`/ssdem/walls` attributes).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Walls {
    /// Height of the upper wall (reference: the top of the first body when it was attached).
    pub upper_z: f64,
    /// Vertical velocity of the upper wall and its layer.
    pub upper_vz: f64,
    /// Mass of the upper wall's degree of freedom; 0 while no wall is attached.
    pub upper_mass: f64,
    /// Tool displacement along x since it was made.
    pub tool_x: f64,
    /// Tool velocity along x.
    pub tool_vx: f64,
}

impl Walls {
    /// Whether the upper wall is attached (compact and abrade).
    pub fn has_upper(&self) -> bool {
        self.upper_mass > 0.0
    }
}
