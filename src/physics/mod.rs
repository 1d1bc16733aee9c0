//! The interaction laws, one per file: the contact law (§2.3.1), the solid joint law
//! (§2.3.2–2.3.3) and plane walls. Each law is a pure function of the pair's state.

pub mod contact;
pub mod joint;
pub mod walls;

/// Parameters of the laws, in dimensionless units, gathered from the scene once per stage.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Laws {
    /// Contact repulsion stiffness K (eq. 1).
    pub k: f64,
    /// Viscous damping coefficient α (eq. 3).
    pub alpha: f64,
    /// Constant adhesion γ (eq. 2).
    pub gamma: f64,
    /// Joint traction stiffness (eq. 6).
    pub kn: f64,
    /// Joint shear stiffness.
    pub ks: f64,
    /// Brittle yield force F̄_y of silica joints.
    pub fy: f64,
    /// Whether joint shear is evaluated.
    pub shear: bool,
    /// Coulomb friction coefficient μ of contacts (0: off, the paper's frictionless law).
    pub mu: f64,
    /// Regularisation speed of the friction: below it the friction is viscous.
    pub v_reg: f64,
    /// Abrasive joints take the silica joints' midpoint shear law (`joint.abrasive_law =
    /// "midpoint"`) instead of the whole-separation spring.
    pub abrasive_midpoint: bool,
}

impl Laws {
    /// A rough critical time step 2/ω_max for a sphere of mass `m` with `z` neighbours. Along
    /// the line of centres a silica joint is K stiff in compression (the contact law) and
    /// K_n in traction (the joint), never both at once; an abrasive joint's spring along the
    /// whole of s adds K_s to either (see [`joint::evaluate_at`]). K + K_n bounds all of
    /// these for the paper's equal stiffnesses. The stiffest mode couples translation with
    /// rotation (2.5·K_s/M, a force at the periphery of a sphere of inertia 0.4·M·R²), so
    /// ω_max² ≈ z·(K + K_n + 2.5·K_s)/M.
    pub fn critical_dt(&self, m: f64, z: f64) -> f64 {
        2.0 / (z * (self.k + self.kn + 2.5 * self.ks) / m).sqrt()
    }

    /// The stability limit of the kick–drift–kick scheme for that sphere: [`Laws::critical_dt`]
    /// reduced for the contact damping, `2/ω_max · (√(1 + α²) − α)` (a damped oscillator
    /// under velocity Verlet is stable for ω·dt below that; α = 0 gives 2/ω_max).
    pub fn stability_limit(&self, m: f64, z: f64) -> f64 {
        let a = self.alpha;
        self.critical_dt(m, z) * ((1.0 + a * a).sqrt() - a)
    }

    /// The default scene's laws (MODEL.md) with damping `alpha` and unbreakable joints: the
    /// laws of the measurement scenes (stability map, accuracy, bench).
    pub fn unbreakable(alpha: f64) -> Laws {
        Laws {
            alpha,
            fy: f64::INFINITY,
            ..Laws::from_scene(&crate::scene::Scene::default())
        }
    }

    /// The laws of a scene.
    pub fn from_scene(s: &crate::scene::Scene) -> Laws {
        Laws {
            k: s.contact.stiffness,
            alpha: s.contact.damping,
            gamma: s.contact.adhesion,
            kn: s.joint.normal_stiffness,
            ks: s.joint.shear_stiffness,
            fy: s.joint.yield_force,
            shear: s.joint.shear,
            mu: s.contact.friction,
            v_reg: s.contact.friction_velocity,
            abrasive_midpoint: s.joint.abrasive_law == "midpoint",
        }
    }
}
