//! The mission thread's vehicle: each call goes to the run loop as a [`Call`] and waits for its
//! [`Answer`]; the loop answers in vehicle time.

use std::path::Path;
use std::sync::Arc;

use crossbeam_channel::{Receiver, Sender};
use missions::{
    Excitation, Fits, Identified, PathSpec, PlaneModel, Recording, Vehicle, VehicleError,
    VehicleState,
};

use crate::identify::experiment::Experiment;
use crate::runtime::IdentifyOutcome;
use crate::{Mode, P};

use super::protocol::{Answer, Call, Reply};

/// A [`Vehicle`] over the channels to the run loop.
pub struct LinkedVehicle {
    calls: Sender<Call>,
    answers: Receiver<Answer>,
    state: VehicleState,
    models: [bool; 2],
    aborted: Option<String>,
    /// The last model installed with `use_model`, for `save_model`.
    used: Option<Arc<[IdentifyOutcome]>>,
}

impl LinkedVehicle {
    /// The mission's end of the channels; `models`: the models the run starts with.
    pub fn new(calls: Sender<Call>, answers: Receiver<Answer>, models: [bool; 2]) -> Self {
        Self {
            calls,
            answers,
            state: VehicleState::default(),
            models,
            aborted: None,
            used: None,
        }
    }

    fn ask(&mut self, call: Call) -> Result<Reply, VehicleError> {
        if let Some(why) = &self.aborted {
            return Err(VehicleError::Aborted(why.clone()));
        }
        let gone = || VehicleError::Aborted("the run has ended".to_string());
        self.calls.send(call).map_err(|_| gone())?;
        let answer = self.answers.recv().map_err(|_| gone())?;
        self.state = answer.state;
        self.models = answer.models;
        match answer.reply {
            Reply::Aborted(why) => {
                self.aborted = Some(why.clone());
                Err(VehicleError::Aborted(why))
            }
            Reply::Refused(why) => Err(VehicleError::Refused(why)),
            reply => Ok(reply),
        }
    }

    fn done(&mut self, call: Call) -> Result<(), VehicleError> {
        self.ask(call).map(|_| ())
    }
}

fn unexpected(reply: &Reply) -> VehicleError {
    VehicleError::Refused(format!("the run answered {reply:?}"))
}

fn param_of(name: &str) -> Result<P, VehicleError> {
    P::from_name(&name.to_uppercase()).ok_or_else(|| {
        VehicleError::Refused(format!(
            "no parameter `{name}` (`ballbot params` lists them)"
        ))
    })
}

fn fits(f: &crate::identify::Fits) -> Fits {
    Fits {
        tilt: f.tilt,
        speed: f.pos_rate,
        rate: f.tilt_rate,
    }
}

/// The script's view of an identification.
pub fn identified(outcomes: Arc<[IdentifyOutcome]>) -> Identified {
    let planes = outcomes
        .iter()
        .map(|o| match &o.result {
            Ok(id) => PlaneModel {
                plane: o.plane.clone(),
                p: Some(id.p),
                fit: Some(fits(&id.fit_percent)),
                fit_truth: id.fit_truth_percent.as_ref().map(fits),
                accepted: id.accepted,
                reason: id.reason.clone(),
            },
            Err(e) => PlaneModel {
                plane: o.plane.clone(),
                p: None,
                fit: None,
                fit_truth: None,
                accepted: false,
                reason: e.to_string(),
            },
        })
        .collect();
    Identified {
        planes,
        data: Arc::new(outcomes),
    }
}

impl Vehicle for LinkedVehicle {
    fn state(&self) -> VehicleState {
        self.state.clone()
    }

    fn arm(&mut self) -> Result<(), VehicleError> {
        self.done(Call::Arm)
    }

    fn disarm(&mut self) -> Result<(), VehicleError> {
        self.done(Call::Disarm)
    }

    fn set_mode(&mut self, mode: &str) -> Result<(), VehicleError> {
        let Some(mode) = Mode::ALL
            .into_iter()
            .find(|m| m.name().eq_ignore_ascii_case(mode))
        else {
            return Err(VehicleError::Refused(format!(
                "no mode `{mode}` (IDLE, BALANCE, IDENTIFY, LQR or TRACK)"
            )));
        };
        self.done(Call::SetMode(mode))
    }

    fn wait(&mut self, seconds: f64) -> Result<(), VehicleError> {
        let until = self.state.time + seconds;
        self.done(Call::Until(until))
    }

    fn next_tick(&mut self, deadline: f64) -> Result<Option<VehicleState>, VehicleError> {
        match self.ask(Call::NextTick(deadline))? {
            Reply::Ticked(true) => Ok(Some(self.state.clone())),
            Reply::Ticked(false) => Ok(None),
            other => Err(unexpected(&other)),
        }
    }

    fn param(&mut self, name: &str) -> Result<f64, VehicleError> {
        let p = param_of(name)?;
        match self.ask(Call::Param(p))? {
            Reply::Value(v) => Ok(v),
            other => Err(unexpected(&other)),
        }
    }

    fn set_param(&mut self, name: &str, value: f64) -> Result<(), VehicleError> {
        let p = param_of(name)?;
        self.done(Call::SetParam(p, value))
    }

    fn excite(&mut self, excitation: &Excitation) -> Result<Recording, VehicleError> {
        match self.ask(Call::Excite(*excitation))? {
            Reply::Recorded(experiment) => Ok(Recording {
                planes: experiment.planes.iter().map(|r| r.plane.clone()).collect(),
                samples: experiment.planes.first().map_or(0, |r| r.d.len()),
                seconds: experiment.planes.first().map_or(0.0, |r| r.d.len() as f64)
                    * experiment.ts,
                ended: self.state.time,
                data: experiment,
            }),
            other => Err(unexpected(&other)),
        }
    }

    fn identify(&mut self, recording: &Recording) -> Result<Identified, VehicleError> {
        let Ok(experiment) = recording.data.clone().downcast::<Experiment>() else {
            return Err(VehicleError::Refused(
                "the recording is not one of this vehicle's".to_string(),
            ));
        };
        match self.ask(Call::Identify(experiment))? {
            Reply::Identified(outcomes) => Ok(identified(outcomes)),
            other => Err(unexpected(&other)),
        }
    }

    fn use_model(&mut self, identified: &Identified) -> Result<(), VehicleError> {
        let Ok(outcomes) = identified.data.clone().downcast::<Arc<[IdentifyOutcome]>>() else {
            return Err(VehicleError::Refused(
                "the identification is not one of this vehicle's".to_string(),
            ));
        };
        let outcomes: Arc<[IdentifyOutcome]> = (*outcomes).clone();
        self.done(Call::UseModel(outcomes.clone()))?;
        self.used = Some(outcomes);
        Ok(())
    }

    fn has_model(&self, plane: &str) -> bool {
        match plane {
            "x" => self.models[0],
            "y" => self.models[1],
            _ => false,
        }
    }

    fn follow(&mut self, path: &PathSpec) -> Result<(), VehicleError> {
        self.done(Call::Follow(path.clone()))
    }

    fn log(&mut self, text: &str) {
        // A log line waits for nothing; an aborted mission logs nothing more to the vehicle.
        let _ = self.ask(Call::Log(text.to_string()));
    }

    fn aborted(&self) -> Option<String> {
        self.aborted.clone()
    }

    fn save_model(&mut self, file: &Path) -> Result<String, VehicleError> {
        let Some(outcomes) = self.used.clone() else {
            return Err(VehicleError::Refused(
                "no model to save: use_model(identify(...)) first".to_string(),
            ));
        };
        match self.ask(Call::SaveModel(file.to_path_buf(), outcomes))? {
            Reply::Saved(what) => Ok(what),
            other => Err(unexpected(&other)),
        }
    }
}
