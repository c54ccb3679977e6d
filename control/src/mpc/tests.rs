//! Tests of the dual-mode MPC on the default ballbot's LQR.

use super::*;
use crate::design::{ModelSource, design_lqr};
use crate::testing;

fn mpc() -> DualModeMpc {
    mpc_with(None, Solvers::default())
}

/// With an active-set budget of `budget` steps (None: the autopilot's default) and `solvers`.
fn mpc_with(budget: Option<usize>, solvers: Solvers) -> DualModeMpc {
    let model = testing::ballbot();
    let design = design_lqr(&model, ModelSource::Truth, &testing::lqr_weights(), 0.005).unwrap();
    let mut settings = testing::mpc_settings();
    if let Some(budget) = budget {
        settings.active_set_budget = budget;
    }
    settings.solvers = solvers;
    DualModeMpc::new(&design, settings, 0.005).unwrap()
}

/// Goldfarb-Idnani, then clarabel (no least-distance form).
const GOLDFARB_IDNANI: Solvers = Solvers {
    least_distance: false,
    goldfarb_idnani: true,
};

/// clarabel alone.
const CLARABEL: Solvers = Solvers {
    least_distance: false,
    goldfarb_idnani: false,
};

/// The inputs of the last solve of kind `kind`.
fn inputs(m: &DualModeMpc, kind: SolveKind) -> &[f64] {
    m.last_inputs(kind).unwrap()
}

#[test]
fn the_predicted_trajectory_is_the_condensed_prediction_of_the_solution() {
    // GIVEN the MPC on each of its paths (unconstrained, least-distance dual,
    // Goldfarb-Idnani, clarabel), from rest and from a state whose bounds bind
    let mut paths = [
        mpc(),
        mpc_with(None, GOLDFARB_IDNANI),
        mpc_with(None, CLARABEL),
    ];
    let mut kinds = Vec::new();
    for m in &mut paths {
        for (z0, target) in [([0.0; 5], 0.01), ([0.0, 0.03, 0.12, 0.1, 0.0], 2.0)] {
            let reference = vec![target; m.settings().horizon];
            let (_, kind) = m.solve(&z0, &[0.0; 4], &reference);
            kinds.push(kind);
            // WHEN its predicted positions are stepped forward
            let mut out = [0.0f32; MAX_HORIZON];
            m.predicted_positions(kind, &mut out);
            // THEN they are Gamma_p z0 + Theta_p U of its input sequence
            let n = m.settings().horizon;
            let u = DVector::from_column_slice(&m.last_inputs(kind).unwrap()[..n]);
            let condensed = &m.predictor.gamma[0] * m.state + &m.predictor.theta[0] * u;
            for k in 0..n {
                assert!(
                    (f64::from(out[k]) - condensed[k]).abs() < 1e-5,
                    "{kind:?}, step {k}: {} against {}",
                    out[k],
                    condensed[k]
                );
            }
        }
    }
    for kind in [
        SolveKind::Unconstrained,
        SolveKind::LeastDistance,
        SolveKind::GoldfarbIdnani,
        SolveKind::Clarabel,
    ] {
        assert!(kinds.contains(&kind), "{kind:?} not reached: {kinds:?}");
    }
}

#[test]
fn a_failed_solve_holds_the_position_where_the_failures_began() {
    let mut m = mpc();
    let reference = vec![1.0; m.settings().horizon];
    let at = |pos: f64| [pos, 0.0, 0.0, 0.0, 0.0];
    // The input a solve would hold 0.4 m with: the steady state of the predictor.
    let (u, kind) = {
        m.fail_solves(true);
        m.solve(&at(0.4), &[0.0; 4], &reference)
    };
    assert_eq!(kind, SolveKind::Failed);
    let held = u * m.predictor.hold_gain;
    assert!((held - 0.4).abs() < 1e-12, "holds {held}");
    // Later failures of the same run keep that position, wherever the robot has got to.
    let (u_later, _) = {
        m.fail_solves(true);
        m.solve(&at(0.43), &[0.0; 4], &reference)
    };
    assert_eq!(u_later, u);
    // The prediction shown for a failed solve is of that held input: it stays near 0.4 m.
    let mut out = [0.0f32; MAX_HORIZON];
    m.predicted_positions(SolveKind::Failed, &mut out);
    let last = f64::from(out[m.settings().horizon - 1]);
    assert!((last - 0.4).abs() < 0.03, "predicted end {last}");
    // A solve that succeeds ends the run; the next failure holds where it happens.
    let (_, kind) = {
        m.fail_solves(false);
        m.solve(&at(0.5), &[0.0; 4], &reference)
    };
    assert_ne!(kind, SolveKind::Failed);
    let (u_next, _) = {
        m.fail_solves(true);
        m.solve(&at(0.7), &[0.0; 4], &reference)
    };
    assert!((u_next * m.predictor.hold_gain - 0.7).abs() < 1e-12);
    // So does a new TRACK.
    m.forget_failure();
    let (u_new, _) = {
        m.fail_solves(true);
        m.solve(&at(0.2), &[0.0; 4], &reference)
    };
    assert!((u_new * m.predictor.hold_gain - 0.2).abs() < 1e-12);
}

#[test]
fn the_active_set_and_clarabel_agree_where_the_bounds_bind() {
    let mut fast = mpc();
    let mut slow = mpc_with(None, CLARABEL);
    // The Goldfarb-Idnani method (slacks as variables) on the same QPs: the same optimum.
    // From its cold start (the slack bounds) the hardest of these states take it more than
    // the run's budget; here it is the reference, so it gets room.
    let mut gi = mpc_with(Some(2000), GOLDFARB_IDNANI);
    let u_max = fast.settings().u_max;
    let mut compared = 0;
    let mut degenerate = 0;
    // States from rest to beyond the bounds (a state past a bound needs the slack), and
    // references up to 2 m away on either side.
    for (i, tilt) in [-0.06, -0.02, 0.0, 0.03, 0.07].into_iter().enumerate() {
        for speed in [-0.2, -0.1, 0.0, 0.12, 0.16] {
            for (j, target) in [-2.0, -0.5, 0.3, 1.0, 2.0].into_iter().enumerate() {
                let z0 = [
                    0.1 * i as f64,
                    tilt,
                    speed,
                    4.0 * tilt,
                    200.0 * (j as f64 - 2.0),
                ];
                let reference = vec![target; 40];
                let (u_fast, fast_kind) = fast.solve(&z0, &[0.0; 4], &reference);
                if fast_kind == SolveKind::Unconstrained {
                    continue;
                }
                // The least-distance dual (Goldfarb-Idnani only where it gives up: none here).
                if fast_kind == SolveKind::GoldfarbIdnani {
                    degenerate += 1;
                } else {
                    assert_eq!(fast_kind, SolveKind::LeastDistance, "{z0:?} -> {target}");
                }
                let (u_gi, kind) = gi.solve(&z0, &[0.0; 4], &reference);
                assert_eq!(kind, SolveKind::GoldfarbIdnani, "{z0:?} -> {target}");
                assert!(
                    (u_fast - u_gi).abs() < 1e-7 * u_max,
                    "{z0:?} -> {target}: least-distance dual {u_fast}, Goldfarb-Idnani {u_gi}"
                );
                let (u_slow, kind) = slow.solve(&z0, &[0.0; 4], &reference);
                assert_eq!(kind, SolveKind::Clarabel);
                assert!(
                    (u_fast - u_slow).abs() < 1e-3 * u_max,
                    "{z0:?} -> {target}: active set {u_fast}, clarabel {u_slow}"
                );
                // Ours is the exact optimum: never worse than clarabel's (which stops at a
                // relative gap of 1e-6).
                let ours = objective(&fast, &inputs(&fast, fast_kind)[..40]);
                let theirs = objective(&slow, &inputs(&slow, SolveKind::Clarabel)[..40]);
                assert!(
                    ours <= theirs + 1e-9 * theirs.abs(),
                    "{z0:?} -> {target}: objective {ours} vs clarabel's {theirs}"
                );
                compared += 1;
            }
        }
    }
    assert!(compared > 50, "only {compared} constrained cases");
    assert_eq!(
        degenerate, 0,
        "{degenerate} of {compared} left to Goldfarb-Idnani"
    );
}

/// The softened QP's objective at `u`, every slack at its least.
fn objective(m: &DualModeMpc, u: &[f64]) -> f64 {
    let s = m.settings;
    let z = m.state;
    let u = DVector::from_column_slice(u);
    let mut j = 0.5 * u.dot(&(&m.predictor.hessian * &u)) + m.f.dot(&u);
    for b in 0..3 {
        let predicted = &m.predictor.gamma[b + 1] * z + &m.predictor.theta[b + 1] * &u;
        for k in 0..s.bounded {
            let slack = (predicted[k].abs() - s.state_bounds[b]).max(0.0);
            j += s.softness * (slack + slack * slack / 2.0);
        }
    }
    j
}
