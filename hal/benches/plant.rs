//! Plant steps per wall second: one frame of the full plant is `step_hz / frame_hz` RK4 steps
//! of both planes (with the motor servos and their saturation) and the yaw axis. A
//! state-feedback law keeps the body up so every frame integrates.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use hal::{MotorCommand, PlanarCommand, Plant, PlantParams};
use std::hint::black_box;

fn plant_steps(c: &mut Criterion) {
    let params = PlantParams::default();
    let substeps = u64::from(params.sim.step_hz / params.sim.frame_hz);
    let mut plant = Plant::new(params, 1);
    // A crude upright-holding law on the true state (u = -K x) so the body never falls.
    let k = [-400.0, -12000.0, -9000.0, -2200.0];
    let command = |plant: &Plant| {
        let s = plant.state();
        let r = plant.mechanics().r;
        let u = |i: usize| -> f64 {
            let p = &s.planes[i];
            -(k[0] * r * p[0] + k[1] * p[1] + k[2] * r * p[2] + k[3] * p[3])
        };
        MotorCommand {
            time_us: plant.time_us(),
            step_rate: plant.kinematics().motors(&PlanarCommand {
                x: u(0),
                y: u(1),
                yaw: 0.0,
            }),
            enable: true,
        }
    };
    for _ in 0..10 {
        let c = command(&plant);
        plant.command(&c);
        plant.step();
    }
    assert!(!plant.held() && !plant.fallen());
    let mut group = c.benchmark_group("plant");
    group.throughput(Throughput::Elements(substeps));
    group.bench_function("frame_of_1ms_steps_both_planes", |b| {
        b.iter(|| {
            let c = command(&plant);
            plant.command(black_box(&c));
            plant.step();
            black_box(plant.state());
        })
    });
    group.finish();
    assert!(!plant.fallen(), "the bench must integrate every frame");
}

criterion_group!(benches, plant_steps);
criterion_main!(benches);
