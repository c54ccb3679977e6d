//! Tests of the identification's steps on records simulated with known parameters.

use super::closed_loop::{self, Segment, simulate};
use super::simulation_error::{Problem, minimum_norm_step, std_dev};
use super::*;
use crate::testing;
use nalgebra::{Matrix4, Vector4};

/// 15 s of the default plant's closed loop, driven by two sines, from a known initial
/// state and tilt offset, its outputs recorded exactly; the controller's commands limited
/// to `u_max`.
fn recorded(truth: [f64; 4], u_max: f64) -> (PlaneRecord, [f64; 8], f64) {
    let ts = testing::TS;
    let p = testing::ballbot().p;
    let radius = testing::RADIUS;
    let n = (15.0 / ts) as usize;
    let mut record = PlaneRecord {
        plane: "y".into(),
        controller: Some(experiment::LoopRecord::of_loop(
            &testing::balance_gains(),
            u_max,
        )),
        d: (0..n)
            .map(|k| {
                let t = k as f64 * ts;
                0.01 * (2.0 * std::f64::consts::PI * 0.43 * t).sin()
                    + 0.005 * (2.0 * std::f64::consts::PI * 1.7 * t).sin()
            })
            .collect(),
        x: vec![[0.0; 4]; n],
        u: vec![0.0; n],
        error: vec![0.0; n],
        integral: vec![0.0; n],
        ..PlaneRecord::default()
    };
    let segment = Segment {
        start: 1,
        len: n - 1,
    };
    let mut out = vec![[0.0; 3]; n - 1];
    let controller = record.controller.unwrap();
    simulate(
        &p,
        &[truth[0], truth[1], truth[2]],
        truth[3],
        &record,
        &controller,
        ts,
        radius,
        segment,
        &mut out,
    );
    for (i, o) in out.iter().enumerate() {
        record.x[i + 1] = [0.0, o[0], o[1], o[2]];
    }
    (record, p, ts)
}

fn problem(record: &PlaneRecord, ts: f64) -> Problem<'_> {
    let estimation = Segment {
        start: 1,
        len: record.len() - 1,
    };
    let measured = &record.x[1..];
    let scale = [1, 2, 3].map(|c| std_dev(measured.iter().map(|m| m[c])).max(1e-9));
    Problem {
        record,
        controller: record.controller.unwrap(),
        ts,
        radius: testing::RADIUS,
        estimation,
        skip: (1.0 / ts) as usize,
        measured,
        scale,
        scratch: vec![[0.0; 3]; record.len()],
    }
}

#[test]
fn the_held_fit_recovers_the_initial_state_and_offset_with_the_limit_clipping_or_not() {
    let truth = [0.02, 0.05, -0.1, 0.004];
    let guess = [0.0, 0.0, 0.0, 0.0];
    // Unclipped: one Gauss-Newton step is exact. Clipped (the start asks for more than 400
    // steps/s, the most it asks being under 500): Levenberg-Marquardt does the fit.
    for (u_max, clips) in [(1e9, false), (400.0, true)] {
        let (record, p, ts) = recorded(truth, u_max);
        let mut problem = problem(&record, ts);
        let controller = problem.controller;
        let clipped = closed_loop::simulate_each(
            &p,
            &[([truth[0], truth[1], truth[2]], truth[3])],
            &record,
            &controller,
            ts,
            problem.radius,
            problem.estimation,
            |_, _| {},
        );
        assert_eq!(clipped.is_some(), clips, "u_max {u_max}");
        let held = problem.held_state(&p, guess).expect("a fit");
        assert!(
            (held[3] - truth[3]).abs() < 1e-6 * truth[3].abs(),
            "u_max {u_max}: offset {} against {}",
            held[3],
            truth[3]
        );
        let mut r = vec![0.0; problem.residual_count()];
        assert!(problem.residuals(&p, &[held[0], held[1], held[2]], held[3], &mut r));
        let rms = (r.iter().map(|v| v * v).sum::<f64>() / r.len() as f64).sqrt();
        // Not zero: the step leaves alone the share of a fast mode that has died out within
        // the skipped first second (what is left of it is 3e-5 of the outputs' sd here).
        assert!(
            rms < 1e-4,
            "u_max {u_max}: residual rms {rms} (of the outputs' sd)"
        );
    }
}

#[test]
fn the_held_step_solves_what_the_data_determine_and_leaves_the_rest() {
    // Two columns of very different size, one column the data barely see, one zero.
    let columns = [
        Vector4::new(3000.0, 0.0, 0.0, 0.0),
        Vector4::new(0.0, 0.002, 0.0, 0.0),
        Vector4::new(0.0, 0.0, 1e-9, 0.0),
        Vector4::new(0.0, 0.0, 0.0, 0.0),
    ];
    let j = Matrix4::from_columns(&columns).transpose();
    let normal = j.transpose() * j;
    let want = Vector4::new(0.5, -2.0, 7.0, 1.0);
    let rhs = normal * want;
    let step = minimum_norm_step(&normal, &rhs).expect("a step");
    assert!((step[0] - 0.5).abs() < 1e-12, "{step:?}");
    assert!((step[1] + 2.0).abs() < 1e-9, "{step:?}");
    // The third column is determined too (each column is scaled to unit size first).
    assert!((step[2] - 7.0).abs() < 1e-6, "{step:?}");
    assert_eq!(step[3], 0.0, "the direction no data see stays where it was");

    // A direction the data hardly see among ones they do: left alone.
    let mut nearly = Matrix4::identity();
    nearly[(0, 1)] = 1.0 - 1e-9;
    nearly[(1, 0)] = 1.0 - 1e-9;
    let rhs = Vector4::new(1.0, 1.0, 0.0, 0.0);
    let step = minimum_norm_step(&nearly, &rhs).expect("a step");
    assert!(
        (step[0] - 0.5).abs() < 1e-6 && (step[1] - 0.5).abs() < 1e-6,
        "{step:?}"
    );
    assert!(minimum_norm_step(&Matrix4::zeros(), &rhs).is_none());
}
