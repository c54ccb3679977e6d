//! One flight: the run loop with its clients attached (the ground stations, the flight
//! recorder, the live view, a mission and its progress line), started before the run and
//! finished after it in the reverse order. SITL and a run on a board differ only in their board
//! and in how they fill [`Clients`].

use crate::Core;
use crate::flightlog::live::LiveView;
use crate::flightlog::{LogError, Recorder, RecorderReport, RecorderSettings};
use crate::gcs::{GcsOptions, GroundStations, LinkReport};
use crate::hub::Hub;
use crate::mission::progress::Progress;
use crate::mission::{MissionReport, MissionRun};
use crate::runtime::{RunConfig, RunSummary, run_with_mission};

/// What a flight attaches to the run.
#[derive(Debug)]
pub struct Clients<'a> {
    /// Ground-station endpoints.
    pub gcs: &'a GcsOptions,
    /// The flight recorder, if any.
    pub log: Option<RecorderSettings>,
    /// The live view's address, if any.
    pub live: Option<&'a str>,
    /// The mission and its `args`, if any.
    pub mission: Option<(missions::Mission, missions::Map)>,
    /// SITL: the loop waits for the mission while its script runs, and the run ends with it.
    pub lockstep: bool,
    /// Whether the run starts with a model of x, y.
    pub models: [bool; 2],
    /// Show the mission's progress line (real time, a terminal).
    pub progress: bool,
}

/// What a flight leaves.
#[derive(Debug)]
pub struct Flight {
    /// The run's summary.
    pub summary: RunSummary,
    /// What each ground-station link counted.
    pub links: Vec<LinkReport>,
    /// What the mission did, when one ran.
    pub mission: Option<MissionReport>,
    /// What the flight recorder wrote, when there was one.
    pub log: Option<RecorderReport>,
}

/// Why a flight could not start or ended in error.
#[derive(Debug, thiserror::Error)]
pub enum FlightError {
    /// A ground-station endpoint.
    #[error("ground-station link: {0}")]
    Gcs(#[from] link::LinkError),
    /// The flight log or the live view.
    #[error("flight log: {0}")]
    Log(#[from] LogError),
    /// The board.
    #[error(transparent)]
    Board(#[from] hal::BoardError),
}

/// Runs `core` against `board` with `clients` attached.
///
/// # Errors
/// [`FlightError`]: a client that cannot start, or a board error. A helper thread that fails
/// (the recorder among them) is in the summary's `thread_failures`, not an error: the flight
/// went on without it.
pub fn fly(
    board: &mut dyn hal::Board,
    core: &mut Core,
    config: &RunConfig,
    clients: Clients,
) -> Result<Flight, FlightError> {
    let mut hub = Hub::default();
    let board_name = clients
        .log
        .as_ref()
        .and_then(|s| s.metadata.get("board").cloned())
        .unwrap_or_else(|| "board".into());
    let recorder = clients
        .log
        .map(|settings| Recorder::start(&mut hub, settings, core))
        .transpose()?;
    if let Some(recorder) = &recorder {
        // A board in process has no wire and ignores the taps (their channels stay out of the
        // file).
        board.tap_wire(recorder.link_taps("/mavlink/hal", &board_name));
    }
    let stations = GroundStations::start(clients.gcs, &mut hub, core.params(), |i, address| {
        let prefix = format!("/mavlink/gcs/{i}");
        recorder
            .as_ref()
            .map(|r| r.link_taps(&prefix, &address.to_string()))
    });
    let stations = match stations {
        Ok(stations) => stations,
        Err(e) => {
            abandon(hub, None, recorder);
            return Err(e.into());
        }
    };
    let live = match clients
        .live
        .map(|address| LiveView::start(&mut hub, address, core))
        .transpose()
    {
        Ok(live) => live,
        Err(e) => {
            abandon(hub, Some(stations), recorder);
            return Err(e.into());
        }
    };
    if let Some(live) = &live {
        eprintln!(
            "ballbot: live view on ws://{} (Foxglove WebSocket)",
            live.address()
        );
    }
    let (mission_run, mut port) = match clients.mission {
        Some((mission, args)) => {
            let (run, port) =
                MissionRun::start(mission, args, clients.lockstep, clients.models, hub.watch());
            (Some(run), Some(port))
        }
        None => (None, None),
    };
    let progress = mission_run
        .as_ref()
        .filter(|_| clients.progress)
        .map(|run| Progress::start(hub.connect(64), run.journal().clone()));
    let summary = run_with_mission(board, core, config, Some(&hub), port.as_mut(), |_, _| {});
    // The port gone, a call the mission still waits on returns aborted and its thread ends.
    drop(port);
    let mission = mission_run.map(MissionRun::finish);
    if let Some(progress) = progress {
        progress.finish();
    }
    let links = stations.finish();
    if let Some(live) = live {
        live.finish();
    }
    // A recorder that failed has said why through the watch: the flight keeps its report.
    let log = recorder.and_then(|r| r.finish().ok());
    let mut summary = summary?;
    // What failed after the last tick (the log's last chunk, a link's goodbye).
    let end = summary.vehicle_seconds;
    summary
        .thread_failures
        .extend(hub.watch().take().into_iter().map(|f| (end, f)));
    Ok(Flight {
        summary,
        log,
        links,
        mission,
    })
}

/// Ends the clients started so far when a later one cannot start: the run never began, and its
/// log is finished all the same (a valid file).
fn abandon(hub: Hub, stations: Option<GroundStations>, recorder: Option<Recorder>) {
    drop(hub);
    if let Some(stations) = stations {
        stations.finish();
    }
    if let Some(recorder) = recorder {
        recorder.finish().ok();
    }
}
