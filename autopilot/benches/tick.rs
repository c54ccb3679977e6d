//! One control tick without MPC (BALANCE and LQR), on frames recorded from a balancing run.

use autopilot::runtime::install_model;
use autopilot::{Command, Core, Mode, ModelSource, Params, PlanarModel};
use criterion::{Criterion, criterion_group, criterion_main};
use hal::{Board, Plant, PlantParams, SensorFrame, SimBoard};
use std::hint::black_box;

fn recorded_core(mode: Mode) -> (Core, Vec<SensorFrame>) {
    let plant = Plant::new(PlantParams::default(), 1);
    let lin = plant.linearize();
    let model = PlanarModel::from_ab(&lin.a, &lin.b);
    let mut board = SimBoard::new(plant);
    let mut core = Core::new(Params::default());
    install_model(&mut core, [model, model], ModelSource::Truth).unwrap();
    let mut frames = Vec::new();
    for k in 0..4000 {
        let frame = board.read_frame().unwrap();
        let commands: &[Command] = match k {
            40 => &[Command::Arm],
            41 if mode != Mode::Balance => &[Command::SetMode(Mode::Lqr)],
            _ => &[],
        };
        let out = core.tick(&frame, commands);
        board.write_command(&out.motor).unwrap();
        if k >= 2000 {
            frames.push(frame);
        }
    }
    (core, frames)
}

fn ticks(c: &mut Criterion) {
    for mode in [Mode::Balance, Mode::Lqr] {
        let (mut core, frames) = recorded_core(mode);
        let mut i = 0;
        c.bench_function(&format!("tick_{}", mode.name().to_lowercase()), |b| {
            b.iter(|| {
                // Frames replay in order; time keeps running forward so dt stays nominal.
                let mut frame = frames[i % frames.len()];
                frame.time_us += (i / frames.len()) as u64 * 10_000_000;
                i += 1;
                black_box(core.tick(black_box(&frame), &[]))
            })
        });
    }
}

criterion_group!(benches, ticks);
criterion_main!(benches);
