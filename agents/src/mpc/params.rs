//! `[control.mpc]`: the parameters shared by the three MPC schemes.

use crate::params::{ParamError, Weights};
use serde::{Deserialize, Serialize};

/// How the end of the horizon is handled (Theorem 2.1 and the alternatives).
///
/// ```toml
/// [control.mpc]
/// terminal = "dare"       # default: terminal cost from the DARE of the scheme's model, no equality
/// # terminal = "equality" # the thesis: Ṽ_u e(k+N_p) = 0 [2.36] + Q_N = Ṽ_sᵀ Π Ṽ_s [2.38]; soft fallback
/// # terminal = "soft"     # the same equality, always as an exact L1 penalty
/// # terminal = "cost-only"# only Q_N = Ṽ_sᵀ Π Ṽ_s, no equality
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum TerminalMode {
    /// The thesis (Theorem 2.1): hard equality on the unstable/unit-circle modes plus the Lyapunov terminal
    /// cost; when the hard QP is infeasible the equality becomes an exact L1 penalty and the step is flagged
    /// as a fallback.
    Equality,
    /// The equality of Theorem 2.1 always as an exact L1 penalty (never infeasible), plus the Lyapunov cost.
    Soft,
    /// Only the Lyapunov terminal cost Q_N = Ṽ_sᵀ Π Ṽ_s [2.38]; the unit-circle modes are free at N_p.
    CostOnly,
    /// Terminal cost P of the DARE of the scheme's prediction model (A, B_own, CᵀQC, R); no equality. Stable
    /// on the nonlinear plant (see `agents/MPC_NOTES.md`).
    #[default]
    Dare,
}

impl TerminalMode {
    /// Config name.
    pub fn name(self) -> &'static str {
        match self {
            TerminalMode::Equality => "equality",
            TerminalMode::Soft => "soft",
            TerminalMode::CostOnly => "cost-only",
            TerminalMode::Dare => "dare",
        }
    }

    /// Every mode.
    pub const ALL: [TerminalMode; 4] =
        [TerminalMode::Equality, TerminalMode::Soft, TerminalMode::CostOnly, TerminalMode::Dare];
}

/// MPC parameters (Table 3.4 and §3.5 defaults: N_p = 9, N_c = 1, Q = 1e5 I, R = I).
///
/// ```toml
/// [control.mpc]
/// np = 9                      # prediction horizon N_p
/// nc = 1                      # control horizon N_c (inputs held after N_c [3.9e])
/// q = [1e5, 1e5, 1e5]         # diag Q_i on z_i = C e_i
/// r = [1.0, 1.0, 1.0]         # diag R_i on δu_i
/// terminal = "dare"           # "equality" (thesis, with soft fallback) | "soft" | "cost-only" | "dare"
/// soft_penalty = 1e9          # L1 weight ρ of the softened terminal equality (per metre / radian)
/// coupling = "graph"          # semi-decentralized: "graph" (own-input gain from the graph) | "thesis"
/// solver = "fast"             # "fast" (exact box-QP path, Clarabel as fallback) | "clarabel" | "checked"
/// ```
///
/// The literal thesis configuration is [`MpcParams::thesis`]: `terminal = "equality"`, `nc = 1`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MpcParams {
    /// Prediction horizon N_p.
    pub np: usize,
    /// Control horizon N_c.
    pub nc: usize,
    /// diag(Q_i).
    pub q: [f64; 3],
    /// diag(R_i).
    pub r: [f64; 3],
    /// Terminal handling.
    pub terminal: TerminalMode,
    /// L1 weight ρ of the softened terminal equality (exact when ρ exceeds the equality's multipliers).
    pub soft_penalty: f64,
    /// Semi-decentralized MPC: the own-input gain of each agent's prediction (see `MPC_NOTES.md`).
    pub coupling: Coupling,
    /// How the bound-constrained QP is solved.
    pub solver: QpSolverKind,
}

/// How an MPC step solves its QP.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum QpSolverKind {
    /// The exact fast path of [`super::box_qp`] (unconstrained minimiser, then a warm-started active set)
    /// for the forms with box bounds only; Clarabel for the terminal-equality forms and whenever the fast
    /// path gives up.
    #[default]
    Fast,
    /// Clarabel's interior-point method on every step: the reference the fast path is tested against.
    Clarabel,
    /// The fast path, with Clarabel solving the same QP beside it on every step; the largest difference
    /// between the two inputs is reported (`qp_check_difference`). For verifying the fast path on a new
    /// scenario; costs Clarabel's time on top of the fast path's.
    Checked,
}

impl QpSolverKind {
    /// Config name.
    pub fn name(self) -> &'static str {
        match self {
            QpSolverKind::Fast => "fast",
            QpSolverKind::Clarabel => "clarabel",
            QpSolverKind::Checked => "checked",
        }
    }
}

/// How a semi-decentralized agent weighs its own input in its prediction e_i(h+1) = A e_i + κ_i B δu_i + …
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Coupling {
    /// κ_i = c·w_ii with the common c ∈ [1, 3] that minimises the team's predicted closed-loop spectral
    /// radius (design time, from the graph and the weights; c = 1 whenever that is already the minimum,
    /// which is the case on every all-pinned team shipped).
    #[default]
    Graph,
    /// κ_i = w_ii: the thesis's [3.24b] literally.
    Thesis,
}

impl Default for MpcParams {
    fn default() -> Self {
        Self {
            np: 9,
            nc: 1,
            q: [1e5; 3],
            r: [1.0; 3],
            terminal: TerminalMode::default(),
            soft_penalty: 1e9,
            coupling: Coupling::default(),
            solver: QpSolverKind::default(),
        }
    }
}

impl MpcParams {
    /// The thesis's own configuration: N_p = 9, N_c = 1, terminal equality with the Lyapunov cost.
    pub fn thesis() -> Self {
        Self { terminal: TerminalMode::Equality, coupling: Coupling::Thesis, ..Self::default() }
    }

    /// Q and R.
    pub fn weights(&self) -> Weights {
        Weights { q: self.q, r: self.r }
    }

    /// Checks horizons, weights and the penalty; errors name the field.
    pub fn validate(&self) -> Result<(), ParamError> {
        if self.np == 0 {
            return Err(ParamError::new("control.mpc.np", "= 0: the prediction horizon must be at least 1"));
        }
        if self.nc == 0 || self.nc > self.np {
            return Err(ParamError::new(
                "control.mpc.nc",
                format!("= {}: the control horizon must satisfy 1 ≤ nc ≤ np = {}", self.nc, self.np),
            ));
        }
        if self.np > 200 {
            return Err(ParamError::new(
                "control.mpc.np",
                format!("= {}: horizons beyond 200 steps are not supported", self.np),
            ));
        }
        self.weights().validate("control.mpc")?;
        if !(self.soft_penalty.is_finite() && self.soft_penalty > 0.0) {
            return Err(ParamError::new(
                "control.mpc.soft_penalty",
                format!("= {}: must be a finite number > 0", self.soft_penalty),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_and_validation() {
        let p = MpcParams::default();
        assert_eq!((p.np, p.nc, p.terminal), (9, 1, TerminalMode::Dare));
        p.validate().unwrap();
        assert_eq!(MpcParams { nc: 0, ..p }.validate().unwrap_err().field, "control.mpc.nc");
        assert!(MpcParams { nc: 10, ..p }.validate().unwrap_err().to_string().contains("nc ≤ np"));
        assert_eq!(MpcParams { np: 0, ..p }.validate().unwrap_err().field, "control.mpc.np");
        assert_eq!(MpcParams { r: [1.0, 0.0, 1.0], ..p }.validate().unwrap_err().field, "control.mpc.r");
        assert!(MpcParams { soft_penalty: f64::NAN, ..p }.validate().is_err());
        assert_eq!(MpcParams::thesis().terminal, TerminalMode::Equality);
    }

    #[test]
    fn toml_round_trip_and_unknown_fields() {
        let p: MpcParams = toml::from_str("np = 12\nterminal = \"cost-only\"").unwrap();
        assert_eq!((p.np, p.nc, p.terminal), (12, 1, TerminalMode::CostOnly));
        assert!(toml::from_str::<MpcParams>("horizon = 3").is_err());
        assert!(toml::from_str::<MpcParams>("terminal = \"hard\"").is_err());
        for s in [QpSolverKind::Fast, QpSolverKind::Clarabel, QpSolverKind::Checked] {
            let p: MpcParams = toml::from_str(&format!("solver = \"{}\"", s.name())).unwrap();
            assert_eq!(p.solver, s);
        }
        assert_eq!(MpcParams::default().solver, QpSolverKind::Fast);
        assert!(toml::from_str::<MpcParams>("solver = \"osqp\"").is_err());
        for m in TerminalMode::ALL {
            let p: MpcParams = toml::from_str(&format!("terminal = \"{}\"", m.name())).unwrap();
            assert_eq!(p.terminal, m);
        }
    }
}
