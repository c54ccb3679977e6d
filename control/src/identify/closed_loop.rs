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
    let len = segment.len.min(out.len());
    let segment = Segment { len, ..segment };
    simulate_each(
        p,
        &[(*x0, tilt_offset)],
        record,
        controller,
        ts,
        radius,
        segment,
        |i, [o]| out[i] = o,
    );
}

/// [`simulate`] from `K` starts `(x0, tilt_offset)` at once, in one pass over the segment:
/// `write(i, outputs)` gets sample `i`'s outputs of each. Each start's outputs are those
/// [`simulate`] gives it, bit for bit; the `K` recursions run side by side, where one alone
/// waits on its own chain of products (3-4x the throughput for 5). Returns the first sample
/// (from the segment's first) at which the command limit clipped a command of any of them:
/// until it does, the outputs are affine in the start.
#[allow(clippy::too_many_arguments)]
pub fn simulate_each<const K: usize>(
    p: &[f64; 8],
    starts: &[([f64; 3], f64); K],
    record: &PlaneRecord,
    controller: &LoopRecord,
    ts: f64,
    radius: f64,
    segment: Segment,
    mut write: impl FnMut(usize, [Outputs; K]),
) -> Option<usize> {
    let d = PlanarModel::new(*p).discretize(ts);
    let k = &controller.k;
    let before = segment.start.saturating_sub(1);
    let (u_prev0, integral0, e_prev0) = if segment.start > 0 {
        (
            record.u[before],
            record.integral[before],
            record.error[before],
        )
    } else {
        (0.0, 0.0, 0.0)
    };
    let mut u_prev = [u_prev0; K];
    let mut integral = [integral0; K];
    let mut e_prev = [e_prev0; K];
    let mut x = starts.map(|(x0, _)| V4::new(0.0, x0[0], x0[1], x0[2]));
    let offset = starts.map(|(_, offset)| offset);
    // The trackball's last reading of the surface position, consistent with x0's speed.
    let mut surface_prev = x.map(|x| (x[0] - radius * x[1]) - ts * (x[2] - radius * x[3]));
    let drive = &record.d[segment.start..segment.start + segment.len];
    let mut clipped = None;
    for (i, &drive) in drive.iter().enumerate() {
        let mut outputs = [[0.0; 3]; K];
        for j in 0..K {
            let xj = x[j];
            let surface = xj[0] - radius * xj[1];
            let speed = (surface - surface_prev[j]) / ts + radius * xj[3];
            surface_prev[j] = surface;
            let tilt = xj[1] + offset[j];
            outputs[j] = [tilt, speed, xj[3]];
            let error = k[0] * xj[0] + k[1] * tilt + (k[2] - 1.0) * speed + k[3] * xj[3] + drive;
            let u = match controller.inner {
                InnerRecord::Pid { kp, ki, kd } => {
                    integral[j] += error * ts;
                    let u = kp * error + ki * integral[j] + kd * (error - e_prev[j]) / ts;
                    e_prev[j] = error;
                    u
                }
                InnerRecord::P { kp } => kp * error,
            };
            if u.abs() > controller.u_max && clipped.is_none() {
                clipped = Some(i);
            }
            let u = u.clamp(-controller.u_max, controller.u_max);
            x[j] = d.a * xj + d.b * u_prev[j];
            u_prev[j] = u;
        }
        write(i, outputs);
    }
    clipped
}

/// The measured outputs of a record, `[tilt, pos', tilt']` per sample.
pub fn measured(record: &PlaneRecord, segment: Segment) -> Vec<Outputs> {
    record.x[segment.start..segment.start + segment.len]
        .iter()
        .map(|x| [x[1], x[2], x[3]])
        .collect()
}
