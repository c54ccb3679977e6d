//! One MPC solve (horizon 40, the default weights and bounds) on the default plant's LQR loop:
//! an unconstrained one (a 20 cm step ahead), and one whose bounds are active (1 m ahead, moving)
//! solved by the least-distance dual (the first constrained solver), by the Goldfarb-Idnani
//! method (the second) and by clarabel (the fallback).

use autopilot::mpc::{DualModeMpc, MpcSettings, SolveKind};
use autopilot::{ModelSource, Params, PlanarModel, design_lqr};
use criterion::{Criterion, criterion_group, criterion_main};
use hal::{Plant, PlantParams};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let lin = Plant::new(PlantParams::default(), 0).linearize();
    let model = PlanarModel::from_ab(&lin.a, &lin.b);
    let params = Params::default();
    let design = design_lqr(&model, ModelSource::Truth, &params, 0.005).unwrap();
    let mut mpc = DualModeMpc::new(&design, MpcSettings::new(&params), 0.005).unwrap();
    // The paper's 20 cm smooth step over 3 s, starting 1 s ahead (as TRACK gives it).
    let step: Vec<f64> = (1..=40)
        .map(|k| 0.2 * autopilot::mpc::reference::smooth_step((k as f64 * 0.1 - 1.0) / 3.0))
        .collect();
    let far = vec![1.0; 40];
    let z_rest = [0.0; 5];
    let z_moving = [0.0, 0.03, 0.12, 0.2, 300.0];
    assert_eq!(
        mpc.solve(&z_rest, &[0.0; 4], &step, false).1,
        SolveKind::Unconstrained
    );
    assert_eq!(
        mpc.solve(&z_moving, &[0.0; 4], &far, false).1,
        SolveKind::ActiveSet
    );
    c.bench_function("mpc_unconstrained", |b| {
        b.iter(|| black_box(mpc.solve(black_box(&z_rest), &[0.0; 4], &step, false)))
    });
    // Cold: from the empty active set, every binding bound added. In a run the previous solve's
    // active set is the start, and few bounds enter or leave.
    mpc.set_warm_start(false);
    c.bench_function("mpc_soft_dual_cold", |b| {
        b.iter(|| black_box(mpc.solve(black_box(&z_moving), &[0.0; 4], &far, false)))
    });
    // Goldfarb-Idnani, cold: from the slack bounds alone (45 steps here).
    mpc.set_skip_soft_dual(true);
    c.bench_function("mpc_active_set_cold", |b| {
        b.iter(|| black_box(mpc.solve(black_box(&z_moving), &[0.0; 4], &far, false)))
    });
    mpc.set_skip_soft_dual(false);
    mpc.set_warm_start(true);
    mpc.set_skip_active_set(true);
    assert_eq!(
        mpc.solve(&z_moving, &[0.0; 4], &far, false).1,
        SolveKind::Clarabel
    );
    let mut group = c.benchmark_group("mpc");
    group.sample_size(20);
    group.bench_function("clarabel", |b| {
        b.iter(|| black_box(mpc.solve(black_box(&z_moving), &[0.0; 4], &far, false)))
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
