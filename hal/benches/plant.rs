//! Plant steps per wall second: one frame of the full plant is `step_hz / frame_hz` RK4 steps of
//! both planes (with the motor servo and its saturation) and the yaw axis.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use hal::{MotorCommand, Plant, PlantParams};
use std::hint::black_box;

fn plant_steps(c: &mut Criterion) {
    let params = PlantParams::default();
    let substeps = u64::from(params.sim.step_hz / params.sim.frame_hz);
    let mut plant = Plant::new(params, 1);
    let command = MotorCommand {
        time_us: 0,
        step_rate: [10.0, -5.0, -5.0],
        enable: true,
    };
    plant.command(&command);
    plant.step();
    let mut group = c.benchmark_group("plant");
    group.throughput(Throughput::Elements(substeps));
    group.bench_function("frame_of_1ms_steps_both_planes", |b| {
        b.iter(|| {
            plant.command(black_box(&command));
            plant.step();
            if plant.held() || plant.fallen() {
                plant = Plant::new(PlantParams::default(), 1);
            }
            black_box(plant.state());
        })
    });
    group.finish();
}

criterion_group!(benches, plant_steps);
criterion_main!(benches);
