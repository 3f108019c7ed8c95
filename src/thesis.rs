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

/// Every thesis table the report reproduces: chapter 3's Tables 3.6–3.8 (from [`CHAPTER_3`]) and chapter 4's
/// Tables 4.1–4.13 (fault accommodation; metrics after t_f = 40 s). Chapter-4 values are transcribed from the
/// thesis text, "—"/"_" cells as `None`.
pub const TABLES: &[ThesisTable] = &[
    // Table 3.6: centralized, semi-decentralized and decentralized MPC, nominal.
    ThesisTable {
        id: "3.6",
        caption: "MPC schemes, nominal (chapter 3)",
        columns: &[
            ch3("centralized", &CHAPTER_3[0]),
            ch3("semi-decentralized", &CHAPTER_3[1]),
            ch3("decentralized", &CHAPTER_3[2]),
        ],
    },
    // Table 3.7: non-cooperative dynamic games, nominal.
    ThesisTable {
        id: "3.7",
        caption: "Non-cooperative game schemes, nominal (chapter 3)",
        columns: &[
            ch3("centralized", &CHAPTER_3[3]),
            ch3("semi-decentralized", &CHAPTER_3[4]),
            ch3("decentralized", &CHAPTER_3[5]),
        ],
    },
    // Table 3.8: centralized non-cooperative vs cooperative game, nominal.
    ThesisTable {
        id: "3.8",
        caption: "Centralized non-cooperative vs cooperative game, nominal (chapter 3)",
        // Table 3.8 prints the non-cooperative column with J_x 1.8 and J_total 9.11e3 where Table 3.7 gives 1.89
        // and 9.1e3 for the same run: stored as Table 3.8 prints it.
        columns: &[ch3("non-cooperative", &TABLE_3_8_NON_COOPERATIVE), ch3("cooperative", &CHAPTER_3[6])],
    },
    // Table 4.1: MPC, 5 % LOE on AUV 2, no FDI and no recovery.
    ThesisTable {
        id: "4.1",
        caption: "MPC, 5 % LOE on AUV 2, no FDI and no recovery",
        columns: &[
            col(
                "centralized",
                "mpc-centralized",
                LOE5,
                [s(0.008), s(0.010), s(0.12), s(0.16), s(116.0), s(14.0), s(24.0), N],
                s(0.51),
                N,
            ),
            col(
                "semi-decentralized",
                "mpc-semi",
                LOE5,
                [s(0.005), s(0.011), s(0.13), s(0.12), s(115.0), s(12.0), s(23.0), N],
                s(0.08),
                N,
            ),
            col(
                "decentralized",
                "mpc-decentralized",
                LOE5,
                [s(1.9), s(0.013), s(1.74), s(0.13), s(4.4e3), s(1.4e3), s(67.0), N],
                s(0.26),
                N,
            ),
        ],
    },
    // Table 4.2: MPC accommodation, 20 % LOE, 20 % FDI error, t_d = 4 s.
    ThesisTable {
        id: "4.2",
        caption: "MPC accommodation, 20 % LOE on AUV 2, 20 % FDI error, t_d = 4 s",
        columns: &[
            col(
                "centralized",
                "mpc-centralized",
                LOE20,
                [s(0.009), s(0.01), s(0.16), s(0.115), s(1.2e3), s(20.4), s(33.0), s(6.2)],
                s(0.51),
                N,
            ),
            col(
                "semi-decentralized",
                "mpc-semi",
                LOE20,
                [s(0.006), s(0.02), s(0.13), s(0.116), s(1.2e3), s(19.9), s(23.0), s(7.2)],
                s(0.08),
                N,
            ),
            col(
                "decentralized",
                "mpc-decentralized",
                LOE20,
                [s(1.95), s(0.024), s(1.74), s(0.13), s(5.1e3), s(1.4e3), s(75.0), s(7.3)],
                s(0.26),
                N,
            ),
        ],
    },
    // Table 4.3: MPC accommodation, 40 % LOE, 7 % FDI error, t_d = 4 s.
    ThesisTable {
        id: "4.3",
        caption: "MPC accommodation, 40 % LOE on AUV 2, 7 % FDI error, t_d = 4 s",
        columns: &[
            col(
                "centralized",
                "mpc-centralized",
                LOE40,
                [s(0.013), s(0.06), s(0.16), s(0.095), s(8.82e3), s(56.0), s(39.0), s(7.0)],
                s(0.49),
                N,
            ),
            col(
                "semi-decentralized",
                "mpc-semi",
                LOE40,
                [s(0.011), s(0.07), s(0.13), s(0.097), s(8.85e3), s(64.0), s(28.0), s(9.1)],
                s(0.07),
                N,
            ),
            col(
                "decentralized",
                "mpc-decentralized",
                LOE40,
                [s(1.9), s(0.08), s(1.74), s(0.1), s(1.15e4), s(1.5e3), s(87.0), s(9.7)],
                s(0.27),
                N,
            ),
        ],
    },
    // Table 4.4: semi-decentralized MPC accommodation, 40 % LOE, 7 % FDI error, t_d = 2 / 4 / 6 s.
    ThesisTable {
        id: "4.4",
        caption: "Semi-decentralized MPC accommodation, 40 % LOE, 7 % FDI error, t_d = 2 / 4 / 6 s",
        columns: &[
            col(
                "t_d = 2 s",
                "mpc-semi",
                LOE40_TD2,
                [s(0.007), s(0.03), s(0.13), s(0.09), s(8.83e3), s(31.0), s(27.0), s(6.0)],
                N,
                N,
            ),
            col(
                "t_d = 4 s",
                "mpc-semi",
                LOE40,
                [s(0.011), s(0.07), s(0.13), s(0.09), s(8.85e3), s(64.0), s(28.0), s(9.0)],
                N,
                N,
            ),
            col(
                "t_d = 6 s",
                "mpc-semi",
                LOE40_TD6,
                [s(0.013), s(0.1), s(0.13), s(0.09), s(8.84e3), s(90.0), s(29.0), s(11.0)],
                N,
                N,
            ),
        ],
    },
    // Table 4.5: MPC accommodation, 40 % LOE with 7 % FDI error on AUVs 2 and 4.
    ThesisTable {
        id: "4.5",
        caption: "MPC accommodation, 40 % LOE on AUVs 2 and 4, 7 % FDI error",
        columns: &[
            col(
                "centralized",
                "mpc-centralized",
                MULTI_24,
                [s(0.02), s(0.08), s(0.15), s(0.11), s(1.75e4), s(81.0), s(32.0), s(8.0)],
                s(0.9),
                N,
            ),
            col(
                "semi-decentralized",
                "mpc-semi",
                MULTI_24,
                [s(0.01), s(0.07), s(0.13), s(0.09), s(1.76e4), s(69.0), s(28.0), s(8.8)],
                s(0.07),
                N,
            ),
        ],
    },
    // Table 4.6: MPC accommodation, 40 / 20 / 40 % LOE on AUVs 2, 4, 5.
    ThesisTable {
        id: "4.6",
        caption: "MPC accommodation, 40 / 20 / 40 % LOE on AUVs 2, 4, 5",
        columns: &[
            col(
                "centralized",
                "mpc-centralized",
                MULTI_245,
                [s(0.027), s(0.07), s(0.16), s(0.12), s(1.87e4), s(76.0), s(35.0), s(7.0)],
                s(0.53),
                N,
            ),
            col(
                "semi-decentralized",
                "mpc-semi",
                MULTI_245,
                [s(0.023), s(0.05), s(0.13), s(0.10), s(1.874e4), s(61.0), s(29.0), s(8.0)],
                s(0.08),
                N,
            ),
        ],
    },
    // Table 4.7: non-cooperative games, 5 % LOE, no FDI and no recovery.
    ThesisTable {
        id: "4.7",
        caption: "Non-cooperative games, 5 % LOE on AUV 2, no FDI and no recovery",
        columns: &[
            col(
                "centralized",
                "game-centralized",
                LOE5,
                [s(0.003), s(0.005), s(0.09), s(0.08), s(120.0), s(6.0), s(22.6464), N],
                N,
                s(43.0),
            ),
            col(
                "semi-decentralized",
                "game-semi",
                LOE5,
                [s(0.002), s(0.008), s(0.08), s(0.10), s(124.0), s(8.0), s(23.0967), N],
                N,
                s(34.0),
            ),
            col(
                "decentralized",
                "game-decentralized",
                LOE5,
                [s(0.005), s(0.01), s(0.13), s(0.12), s(126.0), s(12.0), s(28.1578), N],
                N,
                s(37.0),
            ),
        ],
    },
    // Table 4.8: game accommodation, 20 % LOE, 20 % FDI error, t_d = 4 s.
    ThesisTable {
        id: "4.8",
        caption: "Non-cooperative game accommodation, 20 % LOE on AUV 2, 20 % FDI error, t_d = 4 s",
        columns: &[
            col(
                "centralized",
                "game-centralized",
                LOE20,
                [s(0.003), s(0.011), s(0.09), s(0.09), s(1.201e3), s(10.0), s(22.0), s(5.7)],
                N,
                s(16.0),
            ),
            col(
                "semi-decentralized",
                "game-semi",
                LOE20,
                [s(0.002), s(0.016), s(0.08), s(0.11), s(1.205e3), s(14.0), s(23.0), s(6.1)],
                N,
                s(13.0),
            ),
            col(
                "decentralized",
                "game-decentralized",
                LOE20,
                [s(0.006), s(0.02), s(0.13), s(0.12), s(1.298e3), s(19.0), s(28.0), s(6.2)],
                N,
                s(15.0),
            ),
        ],
    },
    // Table 4.9: game accommodation, 40 % LOE, 7 % FDI error, t_d = 4 s.
    ThesisTable {
        id: "4.9",
        caption: "Non-cooperative game accommodation, 40 % LOE on AUV 2, 7 % FDI error, t_d = 4 s",
        columns: &[
            col(
                "centralized",
                "game-centralized",
                LOE40,
                [s(0.005), s(0.04), s(0.09), s(0.08), s(8.771e3), s(34.0), s(39.0), s(6.5)],
                N,
                s(21.0),
            ),
            col(
                "semi-decentralized",
                "game-semi",
                LOE40,
                [s(0.005), s(0.05), s(0.08), s(0.10), s(8.783e3), s(48.0), s(23.0), s(7.0)],
                N,
                s(17.0),
            ),
            col(
                "decentralized",
                "game-decentralized",
                LOE40,
                [s(0.009), s(0.06), s(0.13), s(0.11), s(8.782e3), s(58.0), s(43.0), s(7.2)],
                N,
                s(19.0),
            ),
        ],
    },
    // Table 4.10: semi-decentralized game accommodation, 40 % LOE, 7 % FDI error, t_d = 2 / 4 / 6 s.
    ThesisTable {
        id: "4.10",
        caption: "Semi-decentralized game accommodation, 40 % LOE, 7 % FDI error, t_d = 2 / 4 / 6 s",
        columns: &[
            col(
                "t_d = 2 s",
                "game-semi",
                LOE40_TD2,
                [s(0.003), s(0.03), s(0.08), s(0.1), s(8.7835e3), s(26.0), s(23.0), s(5.0)],
                N,
                N,
            ),
            col(
                "t_d = 4 s",
                "game-semi",
                LOE40,
                [s(0.005), s(0.05), s(0.08), s(0.1), s(8.7838e3), s(48.0), s(23.0), s(7.0)],
                N,
                N,
            ),
            col(
                "t_d = 6 s",
                "game-semi",
                LOE40_TD6,
                [s(0.006), s(0.08), s(0.08), s(0.1), s(8.7776e3), s(68.0), s(23.0), s(8.0)],
                N,
                N,
            ),
        ],
    },
    // Table 4.11: game accommodation, 40 % LOE with 7 % FDI error on AUVs 2 and 4.
    ThesisTable {
        id: "4.11",
        caption: "Non-cooperative game accommodation, 40 % LOE on AUVs 2 and 4, 7 % FDI error",
        columns: &[
            col(
                "centralized",
                "game-centralized",
                MULTI_24,
                [s(0.01), s(0.05), s(0.10), s(0.10), s(1.745e4), s(50.0), s(39.0), s(6.0)],
                N,
                s(23.0),
            ),
            col(
                "semi-decentralized",
                "game-semi",
                MULTI_24,
                [s(0.009), s(0.07), s(0.08), s(0.12), s(1.746e4), s(65.0), s(42.0), s(7.0)],
                N,
                s(18.0),
            ),
            col(
                "decentralized",
                "game-decentralized",
                MULTI_24,
                [s(0.016), s(0.06), s(0.13), s(0.11), s(1.747e4), s(59.0), s(45.0), s(8.0)],
                N,
                s(19.0),
            ),
        ],
    },
    // Table 4.12: game accommodation, 40 / 20 / 40 % LOE on AUVs 2, 4, 5.
    ThesisTable {
        id: "4.12",
        caption: "Non-cooperative game accommodation, 40 / 20 / 40 % LOE on AUVs 2, 4, 5",
        columns: &[
            col(
                "centralized",
                "game-centralized",
                MULTI_245,
                [s(0.013), s(0.04), s(0.10), s(0.10), s(1.856e4), s(46.0), s(39.0), s(6.0)],
                N,
                s(23.0),
            ),
            col(
                "semi-decentralized",
                "game-semi",
                MULTI_245,
                [s(0.010), s(0.06), s(0.09), s(0.12), s(1.857e4), s(57.0), s(42.0), s(7.0)],
                N,
                s(19.0),
            ),
            col(
                "decentralized",
                "game-decentralized",
                MULTI_245,
                [s(0.021), s(0.04), s(0.13), s(0.11), s(1.858e4), s(52.0), s(45.0), s(8.0)],
                N,
                s(17.0),
            ),
        ],
    },
    // Table 4.13: centralized non-cooperative vs cooperative game accommodation, 40 / 20 / 40 % LOE on 2, 4, 5.
    ThesisTable {
        id: "4.13",
        caption: "Centralized non-cooperative vs cooperative game accommodation, 40 / 20 / 40 % LOE on AUVs 2, 4, 5",
        columns: &[
            col(
                "non-cooperative",
                "game-centralized",
                MULTI_245,
                [s(0.01), s(0.04), s(0.10), s(0.10), s(1.856e4), s(46.0), s(39.0), s(6.8)],
                N,
                s(23.0),
            ),
            col(
                "cooperative",
                "game-cooperative",
                MULTI_245,
                [s(0.03), s(0.03), s(0.19), s(0.09), s(1.858e4), s(54.0), s(28.0), s(6.9)],
                N,
                s(24.0),
            ),
        ],
    },
];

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
