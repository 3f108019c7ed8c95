//! The thesis's published numbers (chapter 3 nominal tables), for reports that print ours beside them.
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

/// The thesis's row for `scheme` in the scenario family `table` ("3" for chapter 3's nominal scenario).
pub fn lookup(table: &str, scheme: &str) -> Option<&'static ThesisRow> {
    if table != "3" {
        return None;
    }
    CHAPTER_3.iter().find(|r| r.scheme == scheme)
}
