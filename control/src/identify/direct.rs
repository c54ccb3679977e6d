//! The direct time-domain least-squares fit from `(u, x)`: finite differences of the measured
//! rates regressed on the measured states and the delayed command. It is here to show, on the
//! same data, why the paper identifies indirectly: the regressors carry the sensor noise that
//! the feedback also puts into `u`, and the estimate is biased.

use nalgebra::{DMatrix, DVector};

use super::experiment::PlaneRecord;

/// `p1..p8` from a direct least-squares fit, or `None` if singular.
pub fn direct_least_squares(record: &PlaneRecord, ts: f64) -> Option<[f64; 8]> {
    let n = record.len().checked_sub(2)?;
    let mut a = DMatrix::<f64>::zeros(n, 4);
    let mut speed_acc = DVector::<f64>::zeros(n);
    let mut tilt_acc = DVector::<f64>::zeros(n);
    for k in 1..=n {
        let x = record.x[k];
        let next = record.x[k + 1];
        let row = k - 1;
        a[(row, 0)] = x[1];
        a[(row, 1)] = x[2];
        a[(row, 2)] = x[3];
        a[(row, 3)] = record.u[k - 1];
        speed_acc[row] = (next[2] - x[2]) / ts;
        tilt_acc[row] = (next[3] - x[3]) / ts;
    }
    if !speed_acc
        .iter()
        .chain(tilt_acc.iter())
        .all(|v| v.is_finite())
    {
        return None;
    }
    let svd = super::bounded_svd(a)?;
    let s = svd.solve(&speed_acc, 1e-12).ok()?;
    let t = svd.solve(&tilt_acc, 1e-12).ok()?;
    Some([s[0], s[1], s[3], t[0], t[1], t[3], s[2], t[2]])
}
