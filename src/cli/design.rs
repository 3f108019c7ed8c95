//! `auvtb model`, `auvtb gains` and `auvtb schemes`: what the designs are, printed.

use super::ScenarioArgs;
use anyhow::{Result, anyhow};
use auv_agents::SchemeKind;
use nalgebra::{DMatrix, Dyn};
use std::path::PathBuf;

/// Printed under `auvtb schemes`: the MPC schemes' one departure from the thesis.
const MPC_TERMINAL_NOTE: &str = "note: the mpc-* schemes default to [control.mpc] terminal = \"dare\", a terminal cost from the DARE \
of each scheme's prediction model, instead of the thesis's terminal equality constraint (Theorem 2.1); \
terminal = \"equality\" is the literal thesis variant (it does not converge on the nonlinear plant with \
N_c = 1; see agents/MPC_NOTES.md).";

/// `auvtb schemes`.
pub fn cmd_schemes() -> Result<bool> {
    for k in SchemeKind::ALL {
        outln!("{:<20} {}", k.name(), k.description());
    }
    outln!();
    outln!("{MPC_TERMINAL_NOTE}");
    Ok(true)
}

fn rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    m.row_iter().map(|r| r.iter().copied().collect()).collect()
}

fn print_matrix(name: &str, m: &DMatrix<f64>) {
    outln!("{name} =");
    for r in m.row_iter() {
        let cells: Vec<String> = r.iter().map(|v| format!("{v:>14.6e}")).collect();
        outln!("  [{}]", cells.join(" "));
    }
}

/// Parses `--gamma VEHICLE=G` or `VEHICLE=GU,GV,GR`.
fn parse_gamma(s: &str) -> Result<(u16, [f64; 3])> {
    let bad = || anyhow!("--gamma {s:?}: expected VEHICLE=G or VEHICLE=GU,GV,GR with each G in (0, 1], e.g. 2=0.6");
    let (id, g) = s.split_once('=').ok_or_else(bad)?;
    let id: u16 = id.trim().parse().map_err(|_| bad())?;
    let v: Vec<f64> = g.split(',').map(|x| x.trim().parse::<f64>()).collect::<Result<_, _>>().map_err(|_| bad())?;
    let g = match v[..] {
        [a] => [a; 3],
        [a, b, c] => [a, b, c],
        _ => return Err(bad()),
    };
    if g.iter().any(|x| !(x.is_finite() && *x > 0.0 && *x <= 1.0)) {
        return Err(bad());
    }
    Ok((id, g))
}

/// `auvtb gains`.
pub fn cmd_gains(
    config: Option<PathBuf>,
    scheme: Option<String>,
    gamma: &[String],
    estimated: bool,
    json: bool,
) -> Result<()> {
    let r = ScenarioArgs { config, scheme, ..ScenarioArgs::default() }.resolve()?;
    let ids: Vec<u16> = r.ids.iter().map(|v| v.get()).collect();
    let mut g = vec![[1.0; 3]; ids.len()];
    for spec in gamma {
        let (id, v) = parse_gamma(spec)?;
        let i = ids
            .iter()
            .position(|x| *x == id)
            .ok_or_else(|| anyhow!("--gamma {spec:?}: vehicle {id} is not in the team {ids:?}"))?;
        g[i] = v;
    }
    if estimated {
        let fdi = r.fdi_emulator();
        for rep in fdi.reports() {
            if let Some(slot) = g.get_mut(rep.vehicle) {
                *slot = rep.gamma_hat;
            }
        }
    }
    let report =
        auv_agents::gains::gains(r.scheme, &r.design, &g).map_err(|e| anyhow!("--scheme {}: {e}", r.scheme.name()))?;
    if json {
        outln!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    outln!("scheme {} · Γ̂ {:?}", r.scheme.name(), report.gamma_hat);
    if let Some(rho) = report.team_spectral_radius {
        outln!("team closed-loop spectral radius {rho:.6}");
    }
    if let Some(x) = &report.exchange {
        outln!("gain exchange: {} rounds, {} messages, {} bytes", x.rounds, x.messages, x.bytes);
    }
    let to_m = |rows: &Vec<Vec<f64>>| DMatrix::from_fn(rows.len(), rows.first().map_or(0, Vec::len), |i, j| rows[i][j]);
    for u in &report.units {
        outln!(
            "\nunit {} · z = {} · members {:?} · t_Iter {}{}",
            u.unit,
            u.state,
            u.members,
            u.iterations,
            u.spectral_radius.map(|r| format!(" · ρ {r:.6}")).unwrap_or_default()
        );
        if let Some(a) = &u.alpha {
            outln!("α = {a:.4?}");
        }
        for p in &u.players {
            print_matrix(&format!("K_{}{}", p.vehicle, if p.applied { "" } else { " (not applied)" }), &to_m(&p.k));
            if let Some(pm) = &p.p {
                print_matrix(&format!("P_{}", p.vehicle), &to_m(pm));
            }
        }
        if let Some(pt) = &u.p_team {
            print_matrix("P̄(α)", &to_m(pt));
        }
    }
    Ok(())
}

/// `auvtb model`.
pub fn cmd_model(config: Option<PathBuf>, json: bool) -> Result<()> {
    let r = ScenarioArgs { config, ..ScenarioArgs::default() }.resolve()?;
    let d = &r.design.model;
    let dm = |m: &dyn Fn() -> DMatrix<f64>| m();
    let ac = dm(&|| DMatrix::from_iterator_generic(Dyn(6), Dyn(6), d.ac.iter().copied()));
    let bc = dm(&|| DMatrix::from_iterator_generic(Dyn(6), Dyn(3), d.bc.iter().copied()));
    let a = dm(&|| DMatrix::from_iterator_generic(Dyn(6), Dyn(6), d.a.iter().copied()));
    let b = dm(&|| DMatrix::from_iterator_generic(Dyn(6), Dyn(3), d.b.iter().copied()));
    let ev = d.eigenvalues();
    let op = r.scenario.model.operating_point;
    if json {
        let doc = serde_json::json!({
            "ts": d.ts,
            "operating_point": { "psi": op.psi, "velocity": op.velocity },
            "Ac": rows(&ac), "Bc": rows(&bc), "A": rows(&a), "B": rows(&b),
            "affine": d.affine.iter().copied().collect::<Vec<f64>>(),
            "eigenvalues": ev.iter().map(|(re, im)| serde_json::json!({"re": re, "im": im})).collect::<Vec<_>>(),
        });
        outln!("{}", serde_json::to_string_pretty(&doc)?);
    } else {
        outln!("operating point: psi = {}, velocity = {:?}; Ts = {} s", op.psi, op.velocity, d.ts);
        print_matrix("Ac", &ac);
        print_matrix("Bc", &bc);
        print_matrix("A", &a);
        print_matrix("B", &b);
        outln!("eigenvalues of A (|λ|):");
        for (re, im) in ev {
            outln!("  {re:+.9} {im:+.9}i   ({:.9})", re.hypot(im));
        }
    }
    Ok(())
}
