//! Identification of 200 s (two periods: 100 s to estimate, 100 s to validate) of 200 Hz data
//! from a simulated IDENTIFY run of the y plane, by each method (the excited lines, the
//! simulation error). The file it identifies is written to
//! `target/identify-bench-experiment.json` for `bench/identify_scipy.py`.

use autopilot::identify::experiment::Experiment;
use autopilot::identify::{ExperimentFile, IdentifySettings, Method, identify_plane};
use autopilot::runtime::run;
use autopilot::sitl::record_identify_config;
use autopilot::{Core, Params};
use criterion::{Criterion, criterion_group, criterion_main};
use hal::{Plant, PlantParams, SimBoard};

fn experiment() -> Experiment {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../target/identify-bench-experiment.json");
    let mut board = SimBoard::new(Plant::new(PlantParams::default(), 1));
    let mut core = Core::new(Params::default());
    let config = record_identify_config([false, true], path.clone(), &Params::default());
    run(&mut board, &mut core, &config, None, |_, _| {}).unwrap();
    Experiment::load(&path).unwrap()
}

fn bench(c: &mut Criterion) {
    let experiment = experiment();
    let mut group = c.benchmark_group("identify");
    group.sample_size(10);
    for (name, method) in [
        ("y_plane_200s_at_200hz_lines", Method::Lines),
        ("y_plane_200s_at_200hz_simulation", Method::Simulation),
    ] {
        let settings = IdentifySettings {
            method,
            ..IdentifySettings::default()
        };
        group.bench_function(name, |b| {
            b.iter(|| {
                identify_plane(&experiment, &experiment.planes[0], &settings, None, None).unwrap()
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
