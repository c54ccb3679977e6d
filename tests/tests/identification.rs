//! Identification recovers the simulated plant's own linearization from closed-loop data.
//! Every test records a real IDENTIFY run: the double loop balancing the nonlinear plant with
//! its sensor noise, the multisine added to the speed error.

use std::path::PathBuf;

use autopilot::identify::ExperimentFile;
use autopilot::identify::direct::direct_least_squares;
use autopilot::identify::experiment::Experiment;
use autopilot::identify::{
    Identification, IdentifyError, IdentifySettings, Method, identify_plane,
};
use autopilot::runtime::{install_model, run};
use autopilot::sitl::record_identify_config;
use autopilot::{Mode, ModelSource, Params, PlanarModel};
use hal::{Board, LinearModel, Plane, Plant, PlantParams, SimBoard};

/// Records an IDENTIFY run of the y plane; returns it with the plant's true `p1..p8`.
fn record(seed: u64, plant: PlantParams) -> (Experiment, [f64; 8]) {
    let (experiment, truth, _) = record_run(seed, plant);
    (experiment, truth)
}

/// [`record`] of the default plant, with the largest tilt of the run after its first 2 s, deg.
fn record_with_tilt(seed: u64) -> (Experiment, [f64; 8], f64) {
    record_run(seed, PlantParams::default())
}

fn record_run(seed: u64, plant: PlantParams) -> (Experiment, [f64; 8], f64) {
    let plant = Plant::new(plant, seed);
    let truth = plant.linearize().paper_parameters();
    let mut board = SimBoard::new(plant);
    let mut core = tests::core();
    let path: PathBuf =
        std::env::temp_dir().join(format!("ballbot-id-{}-{seed}.json", std::process::id()));
    let config = record_identify_config([false, true], path.clone(), &Params::default());
    let summary = run(&mut board, &mut core, &config, None, |_, _| {}).unwrap();
    assert!(!summary.fallen, "the robot fell during IDENTIFY");
    let experiment = Experiment::load(&path).unwrap();
    let _ = std::fs::remove_file(&path);
    (experiment, truth, summary.tilt_deg.max_abs())
}

fn identify(
    experiment: &Experiment,
    truth: [f64; 8],
    initial: Option<[f64; 8]>,
) -> Result<Identification, IdentifyError> {
    let settings = IdentifySettings::default();
    identify_plane(
        experiment,
        &experiment.planes[0],
        &settings,
        Some(truth),
        initial,
    )
}

/// The tolerances: 5 % for p3, p6 and every A entry at least a tenth of the largest in
/// its row, 15 % for the smaller ones.
fn check_tolerances(p: &[f64; 8], truth: &[f64; 8]) -> Vec<String> {
    let rows = [[0usize, 1, 6], [3, 4, 7]];
    let mut bad = Vec::new();
    let mut check = |i: usize, tol: f64| {
        let err = (p[i] - truth[i]).abs() / truth[i].abs();
        if err > tol {
            bad.push(format!(
                "p{} off by {:.1} % (allowed {:.0} %)",
                i + 1,
                100.0 * err,
                100.0 * tol
            ));
        }
    };
    check(2, 0.05);
    check(5, 0.05);
    for row in rows {
        let largest = row.iter().map(|&i| truth[i].abs()).fold(0.0, f64::max);
        for i in row {
            check(
                i,
                if truth[i].abs() >= largest / 10.0 {
                    0.05
                } else {
                    0.15
                },
            );
        }
    }
    bad
}

fn unstable_pole(p: &[f64; 8]) -> f64 {
    LinearModel::from_paper_parameters(p)
        .poles()
        .iter()
        .map(|(re, _)| *re)
        .fold(f64::NEG_INFINITY, f64::max)
}

#[test]
fn five_seeds_recover_the_plants_parameters() {
    for seed in 1..=5 {
        let (experiment, truth) = record(seed, PlantParams::default());
        let id = identify(&experiment, truth, None).unwrap();
        let bad = check_tolerances(&id.p, &truth);
        assert!(bad.is_empty(), "seed {seed}: {bad:?}");
        let f = id.fit_percent;
        let t = id.fit_truth_percent.unwrap();
        for (name, fit, ceiling) in [
            ("tilt", f.tilt, t.tilt),
            ("pos'", f.pos_rate, t.pos_rate),
            ("tilt'", f.tilt_rate, t.tilt_rate),
        ] {
            assert!(fit >= 85.0, "seed {seed}: {name} fit {fit:.1} %");
            assert!(
                fit >= ceiling - 1.0,
                "seed {seed}: {name} fit {fit:.1} % vs the truth's {ceiling:.1} %"
            );
        }
        let (pole, true_pole) = (unstable_pole(&id.p), unstable_pole(&truth));
        assert!(
            (pole - true_pole).abs() <= 0.03 * true_pole,
            "seed {seed}: pole {pole} vs {true_pole}"
        );
        assert!(id.accepted, "seed {seed}: {}", id.reason);
    }
}

#[test]
fn a_start_50_percent_off_converges_to_the_same_answer() {
    let (experiment, truth) = record(6, PlantParams::default());
    let ours = identify(&experiment, truth, None).unwrap();
    let poor = truth.map(|v| 1.5 * v);
    let from_poor = identify(&experiment, truth, Some(poor)).unwrap();
    for i in 0..8 {
        let diff = (from_poor.p[i] - ours.p[i]).abs() / ours.p[i].abs();
        assert!(
            diff < 0.005,
            "p{} {} vs {}",
            i + 1,
            from_poor.p[i],
            ours.p[i]
        );
    }
}

#[test]
fn direct_least_squares_is_biased_where_the_indirect_method_is_not() {
    let (experiment, truth) = record(7, PlantParams::default());
    let direct = direct_least_squares(&experiment.planes[0], experiment.ts).unwrap();
    let worst = (0..8)
        .map(|i| (direct[i] - truth[i]).abs() / truth[i].abs())
        .fold(0.0, f64::max);
    assert!(
        worst > 0.20,
        "direct least squares within {:.1} %",
        100.0 * worst
    );
    let ours = identify(&experiment, truth, None).unwrap();
    assert!(check_tolerances(&ours.p, &truth).is_empty());
}

/// Balances the default plant from 3 deg for `seconds` in LQR designed on `p`.
fn balances_with(p: [f64; 8], seconds: f64, seed: u64) -> f64 {
    let model = PlanarModel::new(p);
    let mut core = tests::core();
    install_model(&mut core, [model, model], ModelSource::Identified).unwrap();
    let mut board = SimBoard::new(tests::plant_at([3.0, -2.0], seed));
    let summary = tests::run_in_process(&mut board, &mut core, &tests::hold_in(Mode::Lqr, seconds));
    assert!(!summary.fallen && summary.final_mode == Mode::Lqr);
    for plane in Plane::BOTH {
        assert!(board.plant().unwrap().position(plane).abs() < 0.1);
    }
    summary.tilt_deg.max_abs()
}

#[test]
fn the_lqr_of_the_identified_model_balances_120_s() {
    let (experiment, truth) = record(8, PlantParams::default());
    let id = identify(&experiment, truth, None).unwrap();
    assert!(id.accepted);
    let max_tilt = balances_with(id.p, 120.0, 9);
    assert!(max_tilt < 1.0, "max tilt {max_tilt}");
}

#[test]
fn five_times_the_noise_still_gives_a_model_whose_lqr_balances() {
    let mut noisy = PlantParams::default();
    noisy.imu.tilt_sigma_deg *= 5.0;
    noisy.imu.rate_sigma_dps *= 5.0;
    noisy.trackball.noise_counts *= 5.0;
    let (experiment, truth) = record(10, noisy);
    let id = identify(&experiment, truth, None).unwrap();
    let errors: Vec<String> = (0..8)
        .map(|i| {
            format!(
                "p{} {:+.1} %",
                i + 1,
                100.0 * (id.p[i] - truth[i]) / truth[i]
            )
        })
        .collect();
    println!(
        "5x noise: {errors:?}, fits {:?}, truth fits {:?}",
        id.fit_percent, id.fit_truth_percent
    );
    assert!(id.accepted, "{}", id.reason);
    let max_tilt = balances_with(id.p, 60.0, 11);
    assert!(max_tilt < 2.0, "max tilt {max_tilt}");
}

#[test]
fn bad_data_is_refused_with_the_reason_never_made_a_model() {
    let (experiment, truth) = record(12, PlantParams::default());
    // Too little data: one and a half periods.
    let mut short = experiment.clone();
    let keep = short.planes[0].len() * 3 / 4;
    let r = &mut short.planes[0];
    r.d.truncate(keep);
    r.x.truncate(keep);
    r.u.truncate(keep);
    r.error.truncate(keep);
    r.integral.truncate(keep);
    let err = identify(&short, truth, None).unwrap_err();
    assert!(matches!(err, IdentifyError::TooLittleData { .. }), "{err}");
    assert!(err.to_string().contains("too little data"));
    // A segment without excitation.
    let mut quiet = experiment.clone();
    let half = quiet.planes[0].len() / 2;
    quiet.planes[0].d[half..].iter_mut().for_each(|d| *d = 0.0);
    let err = identify(&quiet, truth, None).unwrap_err();
    assert_eq!(err, IdentifyError::NoExcitation("validation"));
    // Data that no model of this structure explains: the fit is refused.
    let mut garbage = experiment.clone();
    let n = garbage.planes[0].len();
    for (k, x) in garbage.planes[0].x.iter_mut().enumerate() {
        let shuffled = (k * 7919) % n;
        x[2] = ((shuffled as f64) * 0.37).sin() * 0.05;
    }
    match identify(&garbage, truth, None) {
        Err(e) => assert!(!e.to_string().is_empty()),
        Ok(id) => assert!(
            !id.accepted && !id.reason.is_empty(),
            "accepted garbage: {:?}",
            id.fit_percent
        ),
    }
}

/// One identification's `p`, its predicted standard deviations, and the run's max |tilt| (deg).
type Run = ([f64; 8], [f64; 8], f64);

/// Identifications of `seeds` by each method, recorded in two threads.
fn identify_seeds(seeds: std::ops::RangeInclusive<u64>) -> [Vec<Run>; 2] {
    let seeds: Vec<u64> = seeds.collect();
    let chunks: Vec<Vec<u64>> = seeds
        .chunks(seeds.len().div_ceil(2))
        .map(|c| c.to_vec())
        .collect();
    let runs: Vec<[Run; 2]> = std::thread::scope(|s| {
        let handles: Vec<_> = chunks
            .into_iter()
            .map(|chunk| {
                s.spawn(move || {
                    chunk
                        .into_iter()
                        .map(|seed| {
                            let (experiment, truth, max_tilt) = record_with_tilt(seed);
                            [Method::Lines, Method::Simulation].map(|method| {
                                let settings = IdentifySettings {
                                    method,
                                    ..IdentifySettings::default()
                                };
                                let id = identify_plane(
                                    &experiment,
                                    &experiment.planes[0],
                                    &settings,
                                    Some(truth),
                                    None,
                                )
                                .unwrap();
                                assert!(id.accepted, "seed {seed} {method:?}: {}", id.reason);
                                (id.p, id.p_sigma.expect("a predicted sd"), max_tilt)
                            })
                        })
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap())
            .collect()
    });
    [0, 1].map(|m| runs.iter().map(|r| r[m]).collect())
}

/// Per parameter: the spread over the runs (sample standard deviation over |truth|, %) and the
/// ratio of that standard deviation to the mean predicted one.
fn spread_and_ratio(runs: &[Run], truth: &[f64; 8]) -> [(f64, f64); 8] {
    let n = runs.len() as f64;
    std::array::from_fn(|i| {
        let mean = runs.iter().map(|r| r.0[i]).sum::<f64>() / n;
        let observed =
            (runs.iter().map(|r| (r.0[i] - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        let predicted = runs.iter().map(|r| r.1[i]).sum::<f64>() / n;
        (100.0 * observed / truth[i].abs(), observed / predicted)
    })
}

/// Over 20 seeds of the paper's experiment: the default method (the excited lines) spreads
/// each p by at most 1.5 % of its value at no more than 3.2 deg of tilt, and the predicted
/// standard deviation of each method is its spread within a factor of 1.5 (the honest
/// check; docs/identification.md gives the same over seeds 21-40 and 1-200).
#[test]
fn over_20_seeds_the_spread_of_each_p_is_within_1_5_percent_and_its_sd_is_honest() {
    let truth = Plant::new(PlantParams::default(), 1)
        .linearize()
        .paper_parameters();
    let [lines, simulation] = identify_seeds(1..=20);
    let mut bad = Vec::new();
    let mut table = Vec::new();
    let by_lines = spread_and_ratio(&lines, &truth);
    let by_simulation = spread_and_ratio(&simulation, &truth);
    for i in 0..8 {
        let (spread, ratio) = by_lines[i];
        let (sim_spread, sim_ratio) = by_simulation[i];
        table.push(format!(
            "p{}: lines spread {spread:.2} % (observed / predicted {ratio:.2}), simulation \
             spread {sim_spread:.2} % ({sim_ratio:.2})",
            i + 1
        ));
        if spread > 1.5 {
            bad.push(format!("p{}: spread {spread:.2} % over 1.5 %", i + 1));
        }
        if !(1.0 / 1.5..=1.5).contains(&sim_ratio) {
            bad.push(format!(
                "p{}: simulation observed / predicted {sim_ratio:.2}",
                i + 1
            ));
        }
        if !(1.0 / 1.5..=1.5).contains(&ratio) {
            bad.push(format!("p{}: lines observed / predicted {ratio:.2}", i + 1));
        }
    }
    let max_tilt = lines.iter().map(|r| r.2).fold(0.0, f64::max);
    println!("{}\nmax tilt {max_tilt:.2} deg", table.join("\n"));
    assert!(max_tilt <= 3.25, "max tilt {max_tilt:.2} deg");
    assert!(bad.is_empty(), "{bad:?}\n{}", table.join("\n"));
}
