//! The closed loop as it ran, as a grey-box model in `p1..p8`: the paper's plant (ZOH at the
//! sample period), one sample of input delay, the speed measurement the trackball really makes
//! (the surface motion over the last sample plus `r` times the tilt rate), and the inner
//! controller exactly as it ran (P, or the paper's PID with its integrator), driven by `d`.
//! The IMU's tilt offset left after level calibration is part of the model too: the loop
//! balances the *measured* tilt, so an offset makes the ball roll at a steady speed, which a
//! model without it can only mimic by distorting `p`.
//! Simulating it from `d` alone gives the model's outputs to compare with the measurements.

use crate::model::{PlanarModel, V4};

use super::experiment::{InnerRecord, LoopRecord, PlaneRecord};

/// The outputs compared: tilt, measured ball speed, tilt rate.
pub type Outputs = [f64; 3];

/// A segment of a record to simulate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Segment {
    /// First sample.
    pub start: usize,
    /// Samples.
    pub len: usize,
}

/// Simulates the closed-loop model over a segment, from the plant state `x0 = [tilt, pos',
/// tilt']` at its first sample and the controller state the record holds just before it, with
/// `tilt_offset` on the tilt measurement. Writes the outputs into `out`.
#[allow(clippy::too_many_arguments)]
pub fn simulate(
    p: &[f64; 8],
    x0: &[f64; 3],
    tilt_offset: f64,
    record: &PlaneRecord,
    controller: &LoopRecord,
    ts: f64,
    radius: f64,
    segment: Segment,
    out: &mut [Outputs],
) {
    let d = PlanarModel::new(*p).discretize(ts);
    let k = &controller.k;
    let before = segment.start.saturating_sub(1);
    let (mut u_prev, mut integral, mut e_prev) = if segment.start > 0 {
        (
            record.u[before],
            record.integral[before],
            record.error[before],
        )
    } else {
        (0.0, 0.0, 0.0)
    };
    let mut x = V4::new(0.0, x0[0], x0[1], x0[2]);
    // The trackball's last reading of the surface position, consistent with x0's speed.
    let mut surface_prev = (x[0] - radius * x[1]) - ts * (x[2] - radius * x[3]);
    for (i, o) in out.iter_mut().enumerate().take(segment.len) {
        let sample = segment.start + i;
        let surface = x[0] - radius * x[1];
        let speed = (surface - surface_prev) / ts + radius * x[3];
        surface_prev = surface;
        let tilt = x[1] + tilt_offset;
        *o = [tilt, speed, x[3]];
        let error =
            k[0] * x[0] + k[1] * tilt + (k[2] - 1.0) * speed + k[3] * x[3] + record.d[sample];
        let u = match controller.inner {
            InnerRecord::Pid { kp, ki, kd } => {
                integral += error * ts;
                let u = kp * error + ki * integral + kd * (error - e_prev) / ts;
                e_prev = error;
                u
            }
            InnerRecord::P { kp } => kp * error,
        }
        .clamp(-controller.u_max, controller.u_max);
        x = d.a * x + d.b * u_prev;
        u_prev = u;
    }
}

/// The measured outputs of a record, `[tilt, pos', tilt']` per sample.
pub fn measured(record: &PlaneRecord, segment: Segment) -> Vec<Outputs> {
    record.x[segment.start..segment.start + segment.len]
        .iter()
        .map(|x| [x[1], x[2], x[3]])
        .collect()
}
