//! What a run offers the hub's clients: each tick's sample and the core's events.

use hal::{Board, SensorFrame};

use crate::hub::{BoardLink, Hub, RunEvent, Sample, TickSample};
use crate::mode::Events;
use crate::{Core, TickOutput};

/// Offers a tick to the hub's clients: its events, then its sample.
pub(super) fn publish_tick(
    hub: Option<&Hub>,
    frame: &SensorFrame,
    out: &TickOutput,
    tick_us: f64,
    tick_period: f64,
    board: BoardLink,
    core: &Core,
) {
    let Some(hub) = hub else {
        return;
    };
    publish_events(Some(hub), out.telemetry.time_us, &out.events);
    // The solves of this tick (a plane's last solve stays until its next one).
    let mpc = [hal::Plane::X, hal::Plane::Y].map(|plane| {
        core.last_mpc(plane)
            .filter(|m| m.time_us == out.telemetry.time_us)
    });
    hub.publish(&Sample::Tick(TickSample {
        telemetry: out.telemetry,
        sensors: frame.status,
        tick_us: tick_us as f32,
        budget_us: (tick_period * 1e6) as f32,
        board,
        frame: *frame,
        motor: out.motor,
        mpc,
    }));
}

/// Offers the core's events at `t_us` to the hub's clients.
pub(super) fn publish_events(hub: Option<&Hub>, t_us: u64, events: &Events) {
    if let Some(hub) = hub {
        for event in events.iter() {
            hub.publish(&Sample::Event(RunEvent::Core {
                t_us,
                event: *event,
            }));
        }
    }
}

/// The board link's counts for a tick's sample; `timeouts`: frames that did not come in time.
pub(super) fn board_link(board: &dyn Board, timeouts: u64) -> BoardLink {
    let stats = board.link_stats().unwrap_or_default();
    BoardLink {
        frames: stats.frames,
        bad_frames: stats.bad_frames(),
        timeouts,
    }
}
