//! The paper's published numbers, copied from its Section 8 so that every table can print them
//! beside ours.
//!
//! Source: *Single Landmark Feedback-based Time Optimal Navigation for a Differential Drive
//! Robot*, Section 8.1 (text and Figure 6), Section 8.2 (Table 1) and Section 8.3 (text and
//! Table 2). The values are in the paper's frames and units: reduced-space `x`, `y` and
//! realistic-space `x_R`, `y_R` in metres (MSE in m²), `θ` in radians (MSE in rad²), Table 2 in
//! degrees.

/// Section 8.1: MSE of ε_θ (rad²) with the geometric estimator run at 20, 4 and 1 Hz.
pub const ESTIMATOR_RATE_HZ: [f64; 3] = [20.0, 4.0, 1.0];
/// Section 8.1: the published MSE(ε_θ) in rad² for [`ESTIMATOR_RATE_HZ`].
pub const ESTIMATOR_RATE_MSE_RAD2: [f64; 3] = [3.85e-7, 7.3e-4, 7.8e-3];
/// Section 8.1: "in all cases, ε_θ was kept within ±0.2 radians".
pub const ESTIMATOR_RATE_BOUND_RAD: f64 = 0.2;

/// One column of Table 1 (Section 8.2): the seven statistics of a straight-line run.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Table1Column {
    /// MSE of e_x, the reduced-space x error (m²).
    pub mse_ex: f64,
    /// MSE of e_y, the reduced-space y error (m²).
    pub mse_ey: f64,
    /// Terminal error in the reduced space at t = τ (m).
    pub te_xy: f64,
    /// MSE of e_xR, the realistic-space x error (m²).
    pub mse_exr: f64,
    /// MSE of e_yR, the realistic-space y error (m²).
    pub mse_eyr: f64,
    /// Terminal error in the realistic space at t = τ (m).
    pub te_xryr: f64,
    /// MSE of e_θ (rad²).
    pub mse_etheta: f64,
}

impl Table1Column {
    /// The row labels of Table 1, in the paper's order, with the JSON key of each.
    pub const ROWS: [(&'static str, &'static str); 7] = [
        ("MSE e_x [m²]", "mse_ex"),
        ("MSE e_y [m²]", "mse_ey"),
        ("TE(x, y) [m]", "te_xy"),
        ("MSE e_xR [m²]", "mse_exr"),
        ("MSE e_yR [m²]", "mse_eyr"),
        ("TE(x_R, y_R) [m]", "te_xryr"),
        ("MSE e_θ [rad²]", "mse_etheta"),
    ];

    /// The statistics in the order of [`Self::ROWS`].
    pub fn values(&self) -> [f64; 7] {
        [
            self.mse_ex,
            self.mse_ey,
            self.te_xy,
            self.mse_exr,
            self.mse_eyr,
            self.te_xryr,
            self.mse_etheta,
        ]
    }
}

const fn col(v: [f64; 7]) -> Table1Column {
    Table1Column {
        mse_ex: v[0],
        mse_ey: v[1],
        te_xy: v[2],
        mse_exr: v[3],
        mse_eyr: v[4],
        te_xryr: v[5],
        mse_etheta: v[6],
    }
}

/// Table 1 (Section 8.2), column by column, as published: `(json key, header, column)`.
/// Open loop G, P, C; closed loop ND, G, P, C, G+NM, P+NM, C+NM.
pub const TABLE1: [(&str, &str, Table1Column); 10] = [
    (
        "open_G",
        "open G",
        col([0.345, 0.064, 0.680, 0.006, 0.054, 0.160, 0.004]),
    ),
    (
        "open_P",
        "open P",
        col([0.820, 0.176, 0.273, 0.019, 0.061, 0.243, 0.009]),
    ),
    (
        "open_C",
        "open C",
        col([2.100, 0.380, 2.640, 0.0461, 0.047, 0.514, 0.029]),
    ),
    (
        "closed_ND",
        "closed ND",
        col([0.0, 2.7e-5, 0.008, 0.0, 2.7e-5, 0.008, 0.0]),
    ),
    (
        "closed_G",
        "closed G",
        col([0.021, 0.001, 0.086, 1.6e-4, 3e-4, 0.027, 2.8e-4]),
    ),
    (
        "closed_P",
        "closed P",
        col([0.172, 0.022, 0.474, 1.1e-4, 0.002, 0.042, 0.002]),
    ),
    (
        "closed_C",
        "closed C",
        col([0.027, 0.004, 0.158, 0.001, 7.9e-4, 0.067, 2.6e-4]),
    ),
    (
        "closed_G_NM",
        "closed G+NM",
        col([0.031, 0.013, 0.175, 6.2e-4, 0.015, 0.137, 0.018]),
    ),
    (
        "closed_P_NM",
        "closed P+NM",
        col([0.181, 0.032, 0.473, 3.6e-4, 0.020, 0.085, 0.021]),
    ),
    (
        "closed_C_NM",
        "closed C+NM",
        col([0.035, 0.015, 0.180, 1.6e-4, 0.022, 0.165, 0.020]),
    ),
];

/// The published Table 1 column with JSON key `key`.
pub fn table1_column(key: &str) -> Option<Table1Column> {
    TABLE1.iter().find(|(k, _, _)| *k == key).map(|c| c.2)
}

/// Section 8.3, Table 2: MAE of the final heading (degrees), odometry, straight line.
pub const TABLE2_ODOMETRY_LINE_DEG: f64 = 2.691;
/// Section 8.3, Table 2: MAE of the final heading (degrees), odometry, half-circle arc.
pub const TABLE2_ODOMETRY_ARC_DEG: f64 = 3.251;
/// Section 8.3, Table 2: MAE of the final heading (degrees), geometric estimator, straight line.
pub const TABLE2_GEOMETRIC_LINE_DEG: f64 = 0.032;
/// Section 8.3, Table 2: MAE of the final heading (degrees), geometric estimator, half circle.
pub const TABLE2_GEOMETRIC_ARC_DEG: f64 = 2.897;
/// Section 8.3 (text): mean final distance to (0, 2) on the straight line, metres.
pub const TABLE2_DISTANCE_LINE_M: f64 = 0.055;
/// Section 8.3 (text): mean final distance to (0, 2) on the half-circle arc, metres.
pub const TABLE2_DISTANCE_ARC_M: f64 = 0.078;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table1_has_every_column_once() {
        let keys: Vec<&str> = TABLE1.iter().map(|c| c.0).collect();
        assert_eq!(
            keys,
            [
                "open_G",
                "open_P",
                "open_C",
                "closed_ND",
                "closed_G",
                "closed_P",
                "closed_C",
                "closed_G_NM",
                "closed_P_NM",
                "closed_C_NM"
            ]
        );
        assert_eq!(table1_column("open_C").unwrap().te_xryr, 0.514);
        assert!(table1_column("nope").is_none());
    }

    #[test]
    fn published_closed_loop_beats_open_loop_in_the_realistic_space() {
        for d in ["G", "P", "C"] {
            let open = table1_column(&format!("open_{d}")).unwrap();
            let closed = table1_column(&format!("closed_{d}")).unwrap();
            assert!(closed.te_xryr < open.te_xryr, "{d}");
        }
    }
}
