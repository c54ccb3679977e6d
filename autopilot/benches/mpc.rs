//! One MPC solve (horizon 40, the default weights and bounds) on the default plant's LQR loop:
//! an unconstrained one (a 20 cm step ahead), and one whose bounds are active (1 m ahead, moving)
//! solved by the least-distance dual (the first constrained solver), by the Goldfarb-Idnani
//! method (the second) and by clarabel (the fallback).

use autopilot::mpc::{DualModeMpc, MpcSettings, SolveKind, Solvers};
use autopilot::{FromParams, LqrDesign, ModelSource, Params, PlanarModel, design_lqr};
use criterion::{Criterion, criterion_group, criterion_main};
use hal::{Plant, PlantParams};
use std::hint::black_box;

/// The MPC on `design` trying `solvers` before clarabel.
fn with_solvers(design: &LqrDesign, settings: MpcSettings, solvers: Solvers) -> DualModeMpc {
    DualModeMpc::new(
        design,
        MpcSettings {
            solvers,
            ..settings
        },
        0.005,
    )
    .unwrap()
}

fn bench(c: &mut Criterion) {
    let lin = Plant::new(PlantParams::default(), 0).linearize();
    let model = PlanarModel::from_ab(&lin.a, &lin.b);
    let params = Params::default();
    let design = design_lqr(&model, ModelSource::Truth, &params, 0.005).unwrap();
    let settings = MpcSettings::from_params(&params);
    let mut mpc = with_solvers(&design, settings, Solvers::default());
    // The paper's 20 cm smooth step over 3 s, starting 1 s ahead (as TRACK gives it).
    let step: Vec<f64> = (1..=40)
        .map(|k| 0.2 * autopilot::mpc::reference::smooth_step((k as f64 * 0.1 - 1.0) / 3.0))
        .collect();
    let far = vec![1.0; 40];
    let z_rest = [0.0; 5];
    let z_moving = [0.0, 0.03, 0.12, 0.2, 300.0];
    assert_eq!(
        mpc.solve(&z_rest, &[0.0; 4], &step).1,
        SolveKind::Unconstrained
    );
    assert_eq!(
        mpc.solve(&z_moving, &[0.0; 4], &far).1,
        SolveKind::LeastDistance
    );
    c.bench_function("mpc_unconstrained", |b| {
        b.iter(|| black_box(mpc.solve(black_box(&z_rest), &[0.0; 4], &step)))
    });
    // Cold: from the empty active set, every binding bound added. In a run the previous solve's
    // active set is the start, and few bounds enter or leave.
    mpc.set_warm_start(false);
    c.bench_function("mpc_soft_dual_cold", |b| {
        b.iter(|| black_box(mpc.solve(black_box(&z_moving), &[0.0; 4], &far)))
    });
    // Goldfarb-Idnani, cold: from the slack bounds alone (45 steps here).
    let gi = Solvers {
        least_distance: false,
        goldfarb_idnani: true,
    };
    let mut mpc = with_solvers(&design, settings, gi);
    mpc.set_warm_start(false);
    c.bench_function("mpc_active_set_cold", |b| {
        b.iter(|| black_box(mpc.solve(black_box(&z_moving), &[0.0; 4], &far)))
    });
    let clarabel = Solvers {
        least_distance: false,
        goldfarb_idnani: false,
    };
    let mut mpc = with_solvers(&design, settings, clarabel);
    assert_eq!(mpc.solve(&z_moving, &[0.0; 4], &far).1, SolveKind::Clarabel);
    let mut group = c.benchmark_group("mpc");
    group.sample_size(20);
    group.bench_function("clarabel", |b| {
        b.iter(|| black_box(mpc.solve(black_box(&z_moving), &[0.0; 4], &far)))
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
