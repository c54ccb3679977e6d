//! A small deterministic vehicle for the mission tests, and helpers that run a script on it.
//!
//! Vehicle time advances only in ticks of [`TICK`]: `arm`, `disarm`, `mode`, `set_param` and
//! `identify` take one, `wait` as many as its seconds, `next_tick` one, `excite` [`RECORDED`]
//! seconds, `follow` [`FOLLOWED`] seconds; `param`, `use_model`, `has_model`, `log` and
//! `save_model` answer at once. From [`World::abort_at`] on, every call is aborted, within the
//! tick it reaches that time (as the autopilot does when the ground station takes over).

// Each test file uses a part of the fixture.
#![allow(dead_code)]

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, MutexGuard};

use missions::{
    Excitation, Fits, Identified, Journal, Limits, Map, Mission, MissionEnd, PathSpec, PlaneModel,
    PlaneState, Recording, Vehicle, VehicleError, VehicleState,
};

/// One tick of vehicle time, s.
pub const TICK: f64 = 0.005;
/// What `excite` records, s.
pub const RECORDED: f64 = 2.0;
/// How long `follow` takes, s.
pub const FOLLOWED: f64 = 1.0;

/// The fake vehicle's whole state; the test reads it after the run.
#[derive(Debug)]
pub struct World {
    /// Ticks since the run started.
    pub ticks: u64,
    pub mode: String,
    pub armed: bool,
    pub planes: [PlaneState; 2],
    /// name -> (value, lowest, highest).
    pub params: BTreeMap<String, (f64, f64, f64)>,
    /// From this tick on every call is aborted, with the reason.
    pub abort_at: Option<(u64, String)>,
    /// Whether `identify` accepts its models.
    pub accepts: bool,
    pub models: BTreeSet<String>,
    pub excitations: Vec<Excitation>,
    pub paths: Vec<PathSpec>,
    pub logs: Vec<String>,
    pub saved: Vec<PathBuf>,
    /// Every call the vehicle got, in order (`wait(1)`, `next_tick`, ...).
    pub calls: Vec<String>,
}

impl World {
    /// Vehicle time, s.
    pub fn time(&self) -> f64 {
        self.ticks as f64 * TICK
    }

    fn check_abort(&self) -> Result<(), VehicleError> {
        match &self.abort_at {
            Some((tick, why)) if self.ticks >= *tick => Err(VehicleError::Aborted(why.clone())),
            _ => Ok(()),
        }
    }

    /// Advances `n` ticks, stopping at the tick the abort comes.
    fn advance(&mut self, n: u64) -> Result<(), VehicleError> {
        for _ in 0..n {
            self.ticks += 1;
            self.check_abort()?;
        }
        Ok(())
    }

    fn require_armed(&self) -> Result<(), VehicleError> {
        if self.armed {
            Ok(())
        } else {
            Err(VehicleError::Refused("not armed".to_string()))
        }
    }

    fn state(&self) -> VehicleState {
        VehicleState {
            time: self.time(),
            mode: self.mode.clone(),
            armed: self.armed,
            planes: self.planes,
        }
    }
}

fn ticks_of(seconds: f64) -> u64 {
    (seconds / TICK).round() as u64
}

/// The fake vehicle; clones share one [`World`].
#[derive(Debug, Clone)]
pub struct Fake(Arc<Mutex<World>>);

impl Default for Fake {
    fn default() -> Self {
        Self::new()
    }
}

impl Fake {
    /// Disarmed in IDLE at time 0, with two parameters, accepting its identifications.
    pub fn new() -> Self {
        let params = [
            ("ID_ALPHA".to_string(), (1.0, 0.0, 100.0)),
            ("MIS_SPEED".to_string(), (0.1, 0.01, 2.0)),
        ];
        Self(Arc::new(Mutex::new(World {
            ticks: 0,
            mode: "IDLE".to_string(),
            armed: false,
            planes: [PlaneState::default(); 2],
            params: params.into_iter().collect(),
            abort_at: None,
            accepts: true,
            models: BTreeSet::new(),
            excitations: Vec::new(),
            paths: Vec::new(),
            logs: Vec::new(),
            saved: Vec::new(),
            calls: Vec::new(),
        })))
    }

    /// Every call from vehicle time `seconds` on is aborted with `why`.
    pub fn aborting_at(self, seconds: f64, why: &str) -> Self {
        self.world().abort_at = Some((ticks_of(seconds), why.to_string()));
        self
    }

    /// `identify` refuses its models.
    pub fn refusing_models(self) -> Self {
        self.world().accepts = false;
        self
    }

    /// The shared state.
    pub fn world(&self) -> MutexGuard<'_, World> {
        self.0.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Runs `source` (a built-in mission, default limits) on this vehicle.
    pub fn run(&self, source: &str) -> (MissionEnd, Journal) {
        self.run_mission(&mission(source), Map::new())
    }

    /// Runs `mission` with `args` on this vehicle.
    pub fn run_mission(&self, mission: &Mission, args: Map) -> (MissionEnd, Journal) {
        let journal = Journal::default();
        let end = mission.run(Box::new(self.clone()), args, &journal);
        (end, journal)
    }
}

/// Compiles `source` as a built-in mission with the default limits, or panics with why not.
pub fn mission(source: &str) -> Mission {
    mission_with(source, Limits::default())
}

/// Compiles `source` as a built-in mission with `limits`, or panics with why not.
pub fn mission_with(source: &str, limits: Limits) -> Mission {
    Mission::parse("test.rhai", source, None, limits).unwrap_or_else(|e| panic!("{e}"))
}

/// Runs `source` on a new fake vehicle.
pub fn run(source: &str) -> (MissionEnd, Fake) {
    let fake = Fake::new();
    let (end, _) = fake.run(source);
    (end, fake)
}

/// The failure's message, line and column, or panics with how it ended instead.
pub fn failure(end: &MissionEnd) -> (&str, usize, usize) {
    match end {
        MissionEnd::Failed {
            message,
            line,
            column,
        } => (message, *line, *column),
        other => panic!("expected a failure, got {other:?}"),
    }
}

/// A fresh folder under the system's temporary one, for mission files.
pub fn temp_folder(name: &str) -> PathBuf {
    let folder = std::env::temp_dir().join(format!("missions-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&folder);
    std::fs::create_dir_all(&folder).expect("a temporary folder");
    folder
}

impl Vehicle for Fake {
    fn state(&self) -> VehicleState {
        self.world().state()
    }

    fn arm(&mut self) -> Result<(), VehicleError> {
        let mut w = self.world();
        w.calls.push("arm".to_string());
        w.check_abort()?;
        if w.armed {
            return Err(VehicleError::Refused("already armed".to_string()));
        }
        w.advance(1)?;
        w.armed = true;
        w.mode = "BALANCE".to_string();
        Ok(())
    }

    fn disarm(&mut self) -> Result<(), VehicleError> {
        let mut w = self.world();
        w.calls.push("disarm".to_string());
        w.check_abort()?;
        w.require_armed()?;
        w.advance(1)?;
        w.armed = false;
        w.mode = "IDLE".to_string();
        Ok(())
    }

    fn set_mode(&mut self, mode: &str) -> Result<(), VehicleError> {
        let mut w = self.world();
        w.calls.push(format!("set_mode({mode})"));
        w.check_abort()?;
        match mode {
            "IDLE" | "BALANCE" | "IDENTIFY" | "TRACK" => {}
            "LQR" if w.models.is_empty() => {
                return Err(VehicleError::Refused("LQR needs a model".to_string()));
            }
            "LQR" => {}
            other => return Err(VehicleError::Refused(format!("no mode {other}"))),
        }
        w.require_armed()?;
        w.advance(1)?;
        w.mode = mode.to_string();
        Ok(())
    }

    fn wait(&mut self, seconds: f64) -> Result<(), VehicleError> {
        let mut w = self.world();
        w.calls.push(format!("wait({seconds})"));
        w.check_abort()?;
        w.advance(ticks_of(seconds).max(1))
    }

    fn next_tick(&mut self, deadline: f64) -> Result<Option<VehicleState>, VehicleError> {
        let mut w = self.world();
        w.calls.push("next_tick".to_string());
        w.check_abort()?;
        if w.ticks >= ticks_of(deadline) {
            return Ok(None);
        }
        w.advance(1)?;
        Ok(Some(w.state()))
    }

    fn param(&mut self, name: &str) -> Result<f64, VehicleError> {
        let mut w = self.world();
        w.calls.push(format!("param({name})"));
        w.check_abort()?;
        w.params
            .get(name)
            .map(|(value, ..)| *value)
            .ok_or_else(|| VehicleError::Refused(format!("no parameter {name}")))
    }

    fn set_param(&mut self, name: &str, value: f64) -> Result<(), VehicleError> {
        let mut w = self.world();
        w.calls.push(format!("set_param({name}, {value})"));
        w.check_abort()?;
        let Some(&(_, low, high)) = w.params.get(name) else {
            return Err(VehicleError::Refused(format!("no parameter {name}")));
        };
        if !(low..=high).contains(&value) {
            return Err(VehicleError::Refused(format!(
                "{name} must be from {low} to {high}, not {value}"
            )));
        }
        w.advance(1)?;
        w.params.insert(name.to_string(), (value, low, high));
        Ok(())
    }

    fn excite(&mut self, excitation: &Excitation) -> Result<Recording, VehicleError> {
        let mut w = self.world();
        w.calls.push("excite".to_string());
        w.check_abort()?;
        w.require_armed()?;
        w.excitations.push(*excitation);
        w.mode = "IDENTIFY".to_string();
        w.advance(ticks_of(RECORDED))?;
        w.mode = "BALANCE".to_string();
        let planes = ["x", "y"]
            .into_iter()
            .zip(excitation.planes)
            .filter(|(_, on)| *on)
            .map(|(name, _)| name.to_string())
            .collect();
        Ok(Recording {
            planes,
            samples: ticks_of(RECORDED) as usize,
            seconds: RECORDED,
            ended: w.time(),
            data: Arc::new(()),
        })
    }

    fn identify(&mut self, recording: &Recording) -> Result<Identified, VehicleError> {
        let mut w = self.world();
        w.calls.push("identify".to_string());
        w.check_abort()?;
        w.advance(1)?;
        let accepted = w.accepts;
        let planes = recording
            .planes
            .iter()
            .map(|plane| PlaneModel {
                plane: plane.clone(),
                p: Some([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0]),
                fit: Some(Fits {
                    tilt: if accepted { 95.0 } else { 40.0 },
                    speed: 90.0,
                    rate: 85.0,
                }),
                fit_truth: Some(Fits {
                    tilt: 97.0,
                    speed: 96.0,
                    rate: 94.0,
                }),
                accepted,
                reason: if accepted {
                    "fits above 80 %".to_string()
                } else {
                    "tilt fit 40 % below 80 %".to_string()
                },
            })
            .collect();
        Ok(Identified {
            planes,
            data: Arc::new(()),
        })
    }

    fn use_model(&mut self, identified: &Identified) -> Result<(), VehicleError> {
        let mut w = self.world();
        w.calls.push("use_model".to_string());
        w.check_abort()?;
        if !identified.accepted() {
            return Err(VehicleError::Refused(identified.reason()));
        }
        for plane in &identified.planes {
            w.models.insert(plane.plane.clone());
        }
        Ok(())
    }

    fn has_model(&self, plane: &str) -> bool {
        self.world().models.contains(plane)
    }

    fn follow(&mut self, path: &PathSpec) -> Result<(), VehicleError> {
        let mut w = self.world();
        w.calls.push("follow".to_string());
        w.check_abort()?;
        w.require_armed()?;
        w.paths.push(path.clone());
        w.mode = "TRACK".to_string();
        w.advance(ticks_of(FOLLOWED))
    }

    fn log(&mut self, text: &str) {
        self.world().logs.push(text.to_string());
    }

    fn save_model(&mut self, file: &Path) -> Result<String, VehicleError> {
        let mut w = self.world();
        w.calls.push("save_model".to_string());
        w.check_abort()?;
        if w.models.is_empty() {
            return Err(VehicleError::Refused("no model to save".to_string()));
        }
        w.saved.push(file.to_path_buf());
        Ok(format!("MDL_USE = 1 and the models to {}", file.display()))
    }
}
