//! IDENTIFY's side of a run: the recording of the excited planes while IDENTIFY records, and
//! the worker thread that identifies them once IDENTIFY is done, so the robot keeps balancing
//! meanwhile. A worker that panics is reported as such, never taken for "nothing identified".

use std::sync::Arc;
use std::thread::JoinHandle;

use hal::Plane;

use crate::FromParams;
use crate::core::Core;
use crate::design::ModelSource;
use crate::identify::experiment::{Experiment, LoopRecord, PlaneRecord};
use crate::identify::{ExperimentFile, Identification, IdentifyError, IdentifySettings, identify};
use crate::model::PlanarModel;
use crate::{P, Params, TickOutput};

use super::IdentifyConfig;
use super::models::design_plane;

/// One plane's identification as it went into the run.
#[derive(Debug, Clone)]
pub struct IdentifyOutcome {
    /// "x" or "y".
    pub plane: String,
    /// The result, or why there is none.
    pub result: Result<Identification, IdentifyError>,
}

impl IdentifyOutcome {
    /// One line for a ground station's STATUSTEXT and the log: the plane, whether its model
    /// was accepted, and the fits.
    pub fn summary(&self) -> String {
        match &self.result {
            Ok(id) => {
                let mut text = format!(
                    "{}: {} fits {:.0}/{:.0}/{:.0} %",
                    self.plane,
                    if id.accepted {
                        "model accepted,"
                    } else {
                        "model refused,"
                    },
                    id.fit_percent.tilt,
                    id.fit_percent.pos_rate,
                    id.fit_percent.tilt_rate
                );
                if let Some(sigma) = id.p_sigma {
                    let worst = (0..8).map(|i| sigma[i] / id.p[i].abs()).fold(0.0, f64::max);
                    text.push_str(&format!(", sd<={:.1}%", 100.0 * worst));
                }
                text
            }
            Err(e) => format!("{}: no model: {e}", self.plane),
        }
    }
}

/// What a finished worker left.
#[derive(Debug)]
pub enum WorkerResult {
    /// The identification of each recorded plane.
    Done(Arc<[IdentifyOutcome]>),
    /// The worker panicked, with its message.
    Panicked(Arc<str>),
}

impl WorkerResult {
    /// The event that tells the run's clients.
    pub fn event(&self) -> crate::hub::RunEvent {
        match self {
            WorkerResult::Done(outcomes) => crate::hub::RunEvent::Identified(outcomes.clone()),
            WorkerResult::Panicked(why) => crate::hub::RunEvent::IdentificationFailed(why.clone()),
        }
    }
}

/// What the run's identifications left, for its summary.
#[derive(Debug, Default)]
pub struct Results {
    /// Each plane's identification.
    pub identifications: Vec<IdentifyOutcome>,
    /// Workers that failed, with the message.
    pub failures: Vec<String>,
}

impl Results {
    /// Adds a finished worker's result.
    pub fn add(&mut self, result: WorkerResult) {
        match result {
            WorkerResult::Done(outcomes) => self.identifications.extend(outcomes.iter().cloned()),
            WorkerResult::Panicked(why) => self.failures.push(why.to_string()),
        }
    }
}

/// The recording and the worker.
#[derive(Debug, Default)]
pub struct Identifier {
    recording: Option<Experiment>,
    worker: Option<JoinHandle<Vec<IdentifyOutcome>>>,
    /// The worker runs for a mission, which takes its result.
    for_mission: bool,
}

impl Identifier {
    /// Appends one tick to the recording (started at IDENTIFY's first recorded tick).
    pub fn record(&mut self, core: &Core, out: &TickOutput) {
        if !out.telemetry.recording {
            return;
        }
        let Some(ex) = core.excitation() else {
            return;
        };
        let excited = ex.planes;
        let experiment = self.recording.get_or_insert_with(|| start_recording(core));
        let t = &out.telemetry;
        let planes = Plane::BOTH.into_iter().filter(|p| excited[p.index()]);
        for (plane, record) in planes.zip(&mut experiment.planes) {
            let i = plane.index();
            record.d.push(t.excitation[i]);
            record.x.push(t.states[i]);
            record.u.push(t.planar[i]);
            record.error.push(t.inner_error[i]);
            record.integral.push(t.inner_integral[i]);
        }
    }

    /// Takes the recording so far (IDENTIFY is done), for a caller that identifies it itself
    /// (a mission, or `ballbot identify` on a flight log).
    pub fn take_recording(&mut self) -> Option<Experiment> {
        self.recording.take()
    }

    /// IDENTIFY is done: save the recording if asked and start identifying it.
    pub fn start(&mut self, params: &Params, config: &IdentifyConfig) {
        let Some(experiment) = self.recording.take() else {
            return;
        };
        if let Some(path) = &config.experiment_path
            && let Err(e) = experiment.save(path)
        {
            tracing::error!(error = %e, "cannot save the experiment");
        }
        self.spawn(Arc::new(experiment), params, config);
        self.for_mission = false;
    }

    /// Starts identifying a mission's recording; the mission takes the result.
    pub fn start_for_mission(
        &mut self,
        experiment: Arc<Experiment>,
        params: &Params,
        config: &IdentifyConfig,
    ) {
        self.spawn(experiment, params, config);
        self.for_mission = true;
    }

    /// The mission is gone: the run collects the worker's result itself.
    pub fn hand_back(&mut self) {
        self.for_mission = false;
    }

    /// Whether the running worker (if any) is a mission's.
    pub fn for_mission(&self) -> bool {
        self.worker.is_some() && self.for_mission
    }

    fn spawn(&mut self, experiment: Arc<Experiment>, params: &Params, config: &IdentifyConfig) {
        let params = params.clone();
        let truth = config.truth;
        self.worker = Some(std::thread::spawn(move || {
            let settings = IdentifySettings::from_params(&params);
            identify(&experiment, &settings, truth)
                .into_iter()
                .zip(&experiment.planes)
                .map(|(result, record)| IdentifyOutcome {
                    plane: record.plane.clone(),
                    result,
                })
                .collect()
        }));
    }

    /// The worker's result once it has finished (`wait`: wait for it).
    pub fn finished(&mut self, wait: bool) -> Option<WorkerResult> {
        let done = self
            .worker
            .as_ref()
            .is_some_and(|w| wait || w.is_finished());
        if !done {
            return None;
        }
        let handle = self.worker.take()?;
        Some(match handle.join() {
            Ok(outcomes) => WorkerResult::Done(outcomes.into()),
            Err(panic) => {
                let message = panic
                    .downcast_ref::<&str>()
                    .map(|s| s.to_string())
                    .or_else(|| panic.downcast_ref::<String>().cloned())
                    .unwrap_or_else(|| "a panic without a message".to_string());
                tracing::error!(%message, "the identification worker panicked");
                WorkerResult::Panicked(format!("the identification failed: {message}").into())
            }
        })
    }
}

fn start_recording(core: &Core) -> Experiment {
    let ex = core.excitation().expect("IDENTIFY has an excitation");
    let ts = core.params().loop_period();
    let capacity = (ex.length / ts).ceil() as usize + 1;
    let planes = Plane::BOTH
        .into_iter()
        .filter(|p| ex.planes[p.index()])
        .map(|p| PlaneRecord {
            plane: p.name().to_string(),
            controller: Some(LoopRecord::of_loop(
                &core.balance_gains(),
                core.command_limit(),
            )),
            multisine: Some(ex.multisine[p.index()].into()),
            d: Vec::with_capacity(capacity),
            x: Vec::with_capacity(capacity),
            u: Vec::with_capacity(capacity),
            error: Vec::with_capacity(capacity),
            integral: Vec::with_capacity(capacity),
        })
        .collect();
    Experiment {
        version: 1,
        ts,
        ball_radius: core.params().get(P::BALL_RADIUS),
        period: crate::identify::multisine::PERIOD,
        planes,
    }
}

/// Installs the accepted models; returns whether any was.
pub fn adopt(core: &mut Core, outcomes: &[IdentifyOutcome]) -> bool {
    let mut any = false;
    for outcome in outcomes {
        match &outcome.result {
            Ok(id) if id.accepted => {
                let Ok(plane) = outcome.plane.parse::<Plane>() else {
                    tracing::error!(plane = %outcome.plane, "not a plane: model ignored");
                    continue;
                };
                match design_plane(
                    core,
                    plane,
                    &PlanarModel::new(id.p),
                    ModelSource::Identified,
                ) {
                    Ok(()) => {
                        tracing::info!(plane = %outcome.plane, p = ?id.p, "model accepted");
                        any = true;
                    }
                    Err(e) => {
                        tracing::error!(plane = %outcome.plane, error = %e, "LQR design failed")
                    }
                }
            }
            Ok(id) => tracing::warn!(plane = %outcome.plane, reason = %id.reason, "model refused"),
            Err(e) => tracing::warn!(plane = %outcome.plane, error = %e, "identification refused"),
        }
    }
    any
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_panicking_worker_is_reported() {
        let mut identifier = Identifier {
            recording: None,
            worker: Some(std::thread::spawn(|| panic!("singular matrix"))),
            for_mission: false,
        };
        match identifier.finished(true) {
            Some(WorkerResult::Panicked(message)) => {
                assert!(message.contains("singular matrix"), "{message}")
            }
            other => panic!("expected a panic report, got {other:?}"),
        }
        assert!(identifier.finished(true).is_none());
    }
}
