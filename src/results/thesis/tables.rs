//! The columns of every thesis table the report reproduces, as printed in the thesis.

use super::*;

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
