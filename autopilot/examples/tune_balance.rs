//! How the default BALANCE gains were found: run the double loop against the default simulated
//! plant for a grid of gains and print how well each one balances (max and RMS tilt after 2 s,
//! from a 3 deg start). `cargo run --release -p autopilot --example tune_balance`.

use autopilot::runtime::{RunConfig, Scheduled, Speed, run};
use autopilot::{Command, Core, P, Params};
use hal::{Plant, PlantParams, SimBoard};

fn trial(set: &[(P, f64)], seconds: f64) -> (bool, f64, f64) {
    let mut plant_params = PlantParams::default();
    plant_params.sim.hold_tilt_deg = [3.0, -2.0];
    let latitude = plant_params.wheel.latitude_deg;
    let mut board = SimBoard::new(Plant::new(plant_params, 7));
    let mut params = Params::default();
    for (p, v) in set {
        params.set(*p, *v).unwrap();
    }
    params.set(P::WHEEL_LAT_DEG, latitude).unwrap();
    let mut core = Core::new(params);
    let config = RunConfig {
        duration: seconds,
        speed: Speed::Max,
        schedule: vec![Scheduled {
            t: 0.2,
            command: Command::Arm,
        }],
        stop_on_fall: true,
        settle: 2.0,
        give_up_after: None,
        identify: Default::default(),
        export_qps: None,
        interrupt: None,
    };
    let summary = run(&mut board, &mut core, &config, None, |_, _| {}).unwrap();
    (
        summary.fallen,
        summary.tilt_deg.max_abs(),
        summary.tilt_deg.rms(),
    )
}

fn main() {
    let plant = Plant::new(PlantParams::default(), 0);
    let truth = plant.linearize();
    println!("truth p1..p8 = {:?}", truth.paper_parameters());
    println!("poles = {:?}", truth.poles());
    let mut best = (f64::INFINITY, vec![]);
    for k_th in [1.0, 2.0, 3.0, 4.0, 6.0] {
        for k_yd in [0.9, 1.0, 1.05, 1.1, 1.2] {
            for k_thd in [0.05, 0.1, 0.2, 0.3] {
                for (kp, ki) in [
                    (2000.0, 20000.0),
                    (4000.0, 40000.0),
                    (4000.0, 10000.0),
                    (8000.0, 40000.0),
                ] {
                    let set = vec![
                        (P::BAL_K_TH, k_th),
                        (P::BAL_K_YD, k_yd),
                        (P::BAL_K_THD, k_thd),
                        (P::BAL_KP, kp),
                        (P::BAL_KI, ki),
                    ];
                    let (fallen, max, rms) = trial(&set, 20.0);
                    if !fallen {
                        println!(
                            "k_th {k_th} k_yd {k_yd} k_thd {k_thd} kp {kp} ki {ki}: max {max:.3} rms {rms:.3}"
                        );
                        if max < best.0 {
                            best = (max, set);
                        }
                    }
                }
            }
        }
    }
    println!("best: {best:?}");
}
