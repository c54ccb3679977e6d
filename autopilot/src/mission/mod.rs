//! Missions in a run: a mission thread runs the rhai script against a [`LinkedVehicle`]
//! whose calls the run loop's [`MissionPort`] answers in vehicle time; [`commands`] turns the
//! calls into the core's commands. The shortcut flags
//! (`--balance`, `--identify`, `--track`, and the paper's pipeline) are built-in missions.

pub mod commands;
pub mod models;
pub mod progress;
pub mod protocol;
pub mod shortcuts;
pub mod state;
pub mod vehicle;

use std::thread::JoinHandle;

use missions::{Journal, Limits, Map, Mission, MissionEnd, Step};

use crate::runtime::mission::MissionPort;
use crate::{P, Params};

pub use vehicle::LinkedVehicle;

/// The sandbox's limits from the `MIS_*` parameters.
pub fn limits(params: &Params) -> Limits {
    Limits {
        operations: params.get(P::MIS_OPS) as u64,
        call_depth: params.get(P::MIS_CALL_DEPTH) as usize,
        expr_depth: params.get(P::MIS_EXPR_DEPTH) as usize,
        string_len: params.get(P::MIS_STR_LEN) as usize,
        array_len: params.get(P::MIS_ARRAY_LEN) as usize,
        map_len: params.get(P::MIS_MAP_LEN) as usize,
    }
}

/// What a mission did, for the report.
#[derive(Debug, Clone)]
pub struct MissionReport {
    /// The mission file (or the built-in mission's name).
    pub name: String,
    /// How it ended.
    pub end: MissionEnd,
    /// Each call that changed the vehicle.
    pub steps: Vec<Step>,
}

/// A mission's thread.
#[derive(Debug)]
pub struct MissionRun {
    name: String,
    journal: Journal,
    thread: JoinHandle<Option<MissionEnd>>,
}

impl MissionRun {
    /// Starts `mission` with `args`; the port goes to the run loop (`lockstep` in SITL).
    /// `models`: whether the run starts with a model of x, y (`has_model` before any call). A
    /// panic of the mission's thread is reported to `watch` (the port then sees the thread gone
    /// and ends the mission as failed).
    pub fn start(
        mission: Mission,
        args: Map,
        lockstep: bool,
        models: [bool; 2],
        watch: &crate::watch::ThreadWatch,
    ) -> (MissionRun, MissionPort) {
        let (calls_tx, calls_rx) = crossbeam_channel::bounded(1);
        let (answers_tx, answers_rx) = crossbeam_channel::bounded(1);
        let journal = Journal::default();
        let port = MissionPort::new(calls_rx, answers_tx, lockstep).with_journal(journal.clone());
        let name = mission.name().to_string();
        let thread_journal = journal.clone();
        // Room for the deepest recursion MIS_CALL_DEPTH allows: the engine's "stack overflow"
        // error comes before the thread's own stack runs out.
        let thread = watch
            .spawn("mission", Some(64 << 20), move || {
                let vehicle = LinkedVehicle::new(calls_tx.clone(), answers_rx, models);
                let end = mission.run(Box::new(vehicle), args, &thread_journal);
                let _ = calls_tx.send(protocol::Call::Ended(end.clone()));
                end
            })
            .expect("cannot start the mission thread");
        (
            MissionRun {
                name,
                journal,
                thread,
            },
            port,
        )
    }

    /// The journal, as the mission goes.
    pub fn journal(&self) -> &Journal {
        &self.journal
    }

    /// Waits for the script's end (the run has ended: its port is dropped, so a waiting call
    /// returns aborted) and reports.
    pub fn finish(self) -> MissionReport {
        let end = match self.thread.join() {
            Ok(Some(end)) => end,
            Ok(None) | Err(_) => MissionEnd::Failed {
                message: "the mission thread panicked".to_string(),
                line: 0,
                column: 0,
            },
        };
        MissionReport {
            name: self.name,
            end,
            steps: self.journal.steps(),
        }
    }
}
