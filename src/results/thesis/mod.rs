//! The thesis's published numbers (Tables 3.6–3.8 and 4.1–4.13), for reports that print ours beside them.
//!
//! Tables 3.6 (MPC), 3.7 (non-cooperative games) and 3.8 (cooperative vs non-cooperative centralized game).
//! Values are as printed; `None` where the thesis gives none.

/// One column of a thesis table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThesisRow {
    /// Table it comes from.
    pub table: &'static str,
    /// Scheme name as `auvtb schemes` lists it.
    pub scheme: &'static str,
    /// J_x.
    pub j_x: f64,
    /// J_x̃.
    pub j_xt: f64,
    /// J_x^s.
    pub j_x_s: f64,
    /// J_x̃^s.
    pub j_xt_s: f64,
    /// J_u.
    pub j_u: f64,
    /// J_total.
    pub j_total: f64,
    /// t_s.
    pub t_s: f64,
    /// t̃_s.
    pub t_s_formation: f64,
    /// t_solve [s] (MATLAB) for MPC.
    pub t_solve: Option<f64>,
    /// t_Iter for the games.
    pub t_iter: Option<f64>,
}

const fn row(
    table: &'static str,
    scheme: &'static str,
    v: [f64; 8],
    t_solve: Option<f64>,
    t_iter: Option<f64>,
) -> ThesisRow {
    ThesisRow {
        table,
        scheme,
        j_x: v[0],
        j_xt: v[1],
        j_x_s: v[2],
        j_xt_s: v[3],
        j_u: v[4],
        j_total: v[5],
        t_s: v[6],
        t_s_formation: v[7],
        t_solve,
        t_iter,
    }
}

/// Chapter 3 rows.
pub const CHAPTER_3: &[ThesisRow] = &[
    row("3.6", "mpc-centralized", [2.52, 56.8, 0.13, 3.0e-5, 2.9e4, 1.18e4, 15.4, 9.7], Some(0.53), None),
    row("3.6", "mpc-semi", [2.58, 58.5, 0.10, 8.6e-9, 2.5e4, 1.22e4, 15.8, 7.0], Some(0.06), None),
    row("3.6", "mpc-decentralized", [3.82, 61.0, 1.38, 2.5e-5, 2.6e4, 1.29e4, 22.0, 12.0], Some(0.25), None),
    row("3.7", "game-centralized", [1.89, 43.7, 0.07, 1.8e-13, 8.2e4, 9.1e3, 15.0, 4.4], None, Some(43.0)),
    row("3.7", "game-semi", [1.92, 44.8, 0.06, 7.7e-12, 5.2e4, 9.3e3, 14.5, 5.1], None, Some(34.0)),
    row("3.7", "game-decentralized", [2.04, 46.1, 0.10, 0.01, 4.1e4, 9.6e3, 17.8, 6.8], None, Some(37.0)),
    row("3.8", "game-cooperative", [1.9, 43.3, 0.14, 3.8e-15, 9.4e4, 9.05e3, 18.0, 4.2], None, Some(50.0)),
];

/// Table 3.8's non-cooperative column, as Table 3.8 prints it (its J_x and J_total differ from Table 3.7's
/// centralized game row, [`CHAPTER_3`]`[3]`, in the last digit).
pub const TABLE_3_8_NON_COOPERATIVE: ThesisRow =
    row("3.8", "game-centralized", [1.8, 43.7, 0.07, 1.8e-13, 8.2e4, 9.11e3, 15.0, 4.4], None, Some(43.0));

/// The thesis's column for `scheme` on the thesis scenario `scenario` (its name, the file stem under
/// configs/thesis/), with the id of the table it comes from: chapter 3's Tables 3.6–3.8 and chapter 4's
/// Tables 4.1–4.13 alike. Where several tables have one (Table 3.7's and 3.8's centralized game), the one
/// whose id is `prefer` (the scenario's `thesis_table`), else the first.
pub fn column_for(scenario: &str, prefer: &str, scheme: &str) -> Option<(&'static str, &'static ThesisColumn)> {
    let file = format!("{scenario}.toml");
    let mut found = TABLES
        .iter()
        .flat_map(|t| t.columns.iter().map(move |c| (t.id, c)))
        .filter(|(_, c)| c.config == file && c.scheme == scheme);
    let first = found.next()?;
    Some(std::iter::once(first).chain(found).find(|(id, _)| *id == prefer).unwrap_or(first))
}

/// A measure of Table 3.5 (plus the run-time columns), in the order the thesis's tables list them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Measure {
    /// J_x.
    Jx,
    /// J_x̃.
    Jxt,
    /// J_x^s.
    JxS,
    /// J_x̃^s.
    JxtS,
    /// J_u.
    Ju,
    /// J_total.
    Jtotal,
    /// t_s [s].
    Ts,
    /// t̃_s [s].
    TsFormation,
    /// t_solve [s] per step (the thesis's MATLAB figures; MPC tables).
    TSolve,
    /// t_Iter, Riccati iterations (game tables).
    TIter,
}

impl Measure {
    /// Every measure, in table order.
    pub const ALL: [Measure; 10] = [
        Measure::Jx,
        Measure::Jxt,
        Measure::JxS,
        Measure::JxtS,
        Measure::Ju,
        Measure::Jtotal,
        Measure::Ts,
        Measure::TsFormation,
        Measure::TSolve,
        Measure::TIter,
    ];

    /// The thesis's symbol (markdown-friendly).
    pub fn label(self) -> &'static str {
        match self {
            Measure::Jx => "J_x",
            Measure::Jxt => "J_x̃",
            Measure::JxS => "J_x^s",
            Measure::JxtS => "J_x̃^s",
            Measure::Ju => "J_u",
            Measure::Jtotal => "J_total",
            Measure::Ts => "t_s",
            Measure::TsFormation => "t̃_s",
            Measure::TSolve => "t_solve",
            Measure::TIter => "t_Iter",
        }
    }

    /// Position in [`Measure::ALL`] (and in [`ThesisColumn::values`]).
    pub fn index(self) -> usize {
        self as usize
    }
}

/// One column of a thesis table: a scheme on a scenario, with the thesis's value of each measure.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThesisColumn {
    /// Column heading (scheme, or the varied parameter).
    pub label: &'static str,
    /// Scheme name as `auvtb schemes` lists it.
    pub scheme: &'static str,
    /// Scenario file under `configs/thesis/`.
    pub config: &'static str,
    /// Values in [`Measure::ALL`] order; `None` where the thesis prints "—", "_" or nothing.
    pub values: [Option<f64>; 10],
}

/// One thesis table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThesisTable {
    /// "3.6", "4.1", …
    pub id: &'static str,
    /// Short caption.
    pub caption: &'static str,
    /// Columns in the thesis's order.
    pub columns: &'static [ThesisColumn],
}

impl ThesisTable {
    /// The scenario files the table's columns run on, without repeats, in column order.
    pub fn configs(&self) -> Vec<&'static str> {
        let mut v: Vec<&'static str> = Vec::new();
        for c in self.columns {
            if !v.contains(&c.config) {
                v.push(c.config);
            }
        }
        v
    }
}

const N: Option<f64> = None;

const fn s(v: f64) -> Option<f64> {
    Some(v)
}

/// A column without run-time figures: `v` = J_x, J_x̃, J_x^s, J_x̃^s, J_u, J_total, t_s, t̃_s.
const fn col(
    label: &'static str,
    scheme: &'static str,
    config: &'static str,
    v: [Option<f64>; 8],
    t_solve: Option<f64>,
    t_iter: Option<f64>,
) -> ThesisColumn {
    ThesisColumn { label, scheme, config, values: [v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], t_solve, t_iter] }
}

/// The thesis scenario files behind the tables (configs/thesis/).
pub(crate) const LOE5: &str = "ch4-loe5-norecovery.toml";
pub(crate) const LOE20: &str = "ch4-loe20-fdi20.toml";
pub(crate) const LOE40: &str = "ch4-loe40-fdi7.toml";
pub(crate) const LOE40_TD2: &str = "ch4-loe40-fdi7-td2.toml";
pub(crate) const LOE40_TD6: &str = "ch4-loe40-fdi7-td6.toml";
pub(crate) const MULTI_24: &str = "ch4-multi-2-4.toml";
pub(crate) const MULTI_245: &str = "ch4-multi-2-4-5.toml";
pub(crate) const NOMINAL: &str = "ch3-nominal.toml";

const fn ch3(label: &'static str, r: &ThesisRow) -> ThesisColumn {
    col(
        label,
        r.scheme,
        NOMINAL,
        [s(r.j_x), s(r.j_xt), s(r.j_x_s), s(r.j_xt_s), s(r.j_u), s(r.j_total), s(r.t_s), s(r.t_s_formation)],
        r.t_solve,
        r.t_iter,
    )
}

mod tables;
pub use tables::TABLES;

/// The bargaining weights α the thesis reports for the cooperative centralized accommodation with faults on
/// AUVs 2, 4 and 5 (text before Table 4.13).
pub const ALPHA_4_13: [f64; 5] = [0.2222, 0.1748, 0.2222, 0.2059, 0.1748];

/// The thesis's largest FDI error that still meets J_x^s ≤ 0.2 (text before Tables 4.2/4.3 and 4.8/4.9):
/// (LOE, centralized, semi-decentralized).
pub const MAX_FDI_ERROR: [(f64, f64, f64); 2] = [(0.2, 0.40, 0.20), (0.4, 0.13, 0.07)];

/// The table with id `id`.
pub fn table(id: &str) -> Option<&'static ThesisTable> {
    TABLES.iter().find(|t| t.id == id)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_thesis_scenario_finds_its_columns() {
        // Chapter 3: the MPC from Table 3.6; the centralized game from 3.7 unless 3.8 is preferred.
        let (t, c) = column_for("ch3-nominal", "3", "mpc-semi").unwrap();
        assert_eq!((t, c.values[0]), ("3.6", Some(2.58)));
        assert_eq!(column_for("ch3-nominal", "3", "game-centralized").unwrap().0, "3.7");
        assert_eq!(column_for("ch3-nominal", "3.8", "game-centralized").unwrap().0, "3.8");
        // Chapter 4: the MPC table and the game table of the same scenario file.
        let (t, c) = column_for("ch4-loe20-fdi20", "4.2", "mpc-semi").unwrap();
        assert_eq!((t, c.values[2]), ("4.2", Some(0.13)));
        let (t, c) = column_for("ch4-loe20-fdi20", "4.2", "game-semi").unwrap();
        assert!(t.starts_with("4.") && t != "4.2" && c.config == LOE20, "{t}");
        // Every chapter-4 config has a column for at least one scheme, and the baseline has none.
        for cfg in [LOE5, LOE20, LOE40, LOE40_TD2, LOE40_TD6, MULTI_24, MULTI_245] {
            let stem = cfg.trim_end_matches(".toml");
            let schemes = ["mpc-centralized", "mpc-semi", "game-centralized", "game-semi", "game-decentralized"];
            assert!(schemes.iter().any(|s| column_for(stem, "", s).is_some()), "{cfg}");
            assert!(column_for(stem, "", "lqr").is_none());
        }
        assert!(column_for("my-own-scenario", "3", "mpc-semi").is_none());
        // Table 3.8's non-cooperative column as Table 3.8 prints it, not Table 3.7's row.
        let (t, c) = column_for("ch3-nominal", "3.8", "game-centralized").unwrap();
        assert_eq!((t, c.values[0], c.values[5]), ("3.8", Some(1.8), Some(9.11e3)));
        assert_eq!(column_for("ch3-nominal", "3.7", "game-centralized").unwrap().1.values[0], Some(1.89));
    }
}
