//! The cost of one Goldfarb-Idnani iteration on random dense QPs of the MPC's sizes (n = 40 to
//! 230 variables, 2n rows involving every variable), cold: the constant behind the rule that
//! an active-set budget fits a control tick (`autopilot/src/params/rules.rs`). Prints the
//! iterations a solve takes, so the time per iteration over `n^2` follows from criterion's time.

use autopilot::mpc::active_set::{DualActiveSet, Normal};
use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::DMatrix;
use std::hint::black_box;

/// A random QP of `n` variables: its solver, linear term and bounds.
fn random_qp(n: usize, next: &mut impl FnMut() -> f64) -> (DualActiveSet, Vec<f64>, Vec<f64>) {
    let a = DMatrix::from_fn(n, n, |_, _| next());
    let h = &a * a.transpose() + DMatrix::identity(n, n);
    let normals: Vec<Normal> = (0..2 * n)
        .map(|_| Normal {
            entries: (0..n).map(|i| (i, next())).collect(),
            scale: 1.0,
        })
        .collect();
    let mut qp = DualActiveSet::new(&h, normals, vec![]).expect("a positive definite Hessian");
    qp.set_warm_start(false);
    qp.set_iteration_limit(100_000);
    let linear: Vec<f64> = (0..n).map(|_| 50.0 * next()).collect();
    let bounds: Vec<f64> = (0..2 * n).map(|_| -next().abs()).collect();
    (qp, linear, bounds)
}

fn bench(c: &mut Criterion) {
    let mut state = 11u64;
    let mut next = move || {
        state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let mut group = c.benchmark_group("active_set_cold");
    group.sample_size(20);
    for n in [40, 70, 140, 230] {
        let (mut qp, linear, bounds) = random_qp(n, &mut next);
        let mut x = vec![0.0; n];
        let iterations = qp.solve(&linear, &bounds, &mut x).expect("a solution");
        eprintln!("n = {n}: {iterations} iterations a solve");
        group.bench_function(format!("n{n}"), |b| {
            b.iter(|| black_box(qp.solve(&linear, &bounds, &mut x).expect("a solution")))
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
