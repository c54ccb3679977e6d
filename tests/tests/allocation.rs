//! The control tick allocates nothing: BALANCE, LQR, and TRACK with the MPC's constrained
//! solves (the active-set path) included; nor does the hub's side of a tick (taking requests,
//! answering them, publishing samples to a slow client). Counted by a global allocator that
//! counts only on the thread that asked for it, so the tests do not mix.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

use autopilot::hub::{Hub, RunEvent, Sample, TickSample};
use autopilot::mpc::SolveKind;
use autopilot::mpc::reference::Reference;
use autopilot::{Command, Event, Mode, Outcome, P};
use hal::{Board, Plane, SimBoard};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}

// SAFETY: every call is forwarded to the system allocator unchanged; the counter only observes.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.with(Cell::get) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: the caller's contract is passed on as it is.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: as above.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if COUNTING.with(Cell::get) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: as above.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn the_control_tick_allocates_nothing_in_any_mode() {
    let plant = tests::plant_at([2.0, -1.0], 4);
    let mut core = tests::lqr_core(tests::truth_model(&plant));
    let mut board = SimBoard::new(plant);
    // 1 m in 1 s: far more than the 15 cm/s bound allows, so the bounds bind.
    let step = Reference::SmoothStep {
        axis: Plane::Y,
        from: [0.0; 2],
        distance: 1.0,
        start: 7.0,
        duration: 1.0,
    };
    let mut commands = Vec::with_capacity(2);
    let (mut counted, mut constrained) = (0, 0);
    let mut allocations_by_mode = Vec::new();
    for tick in 0..4_000u32 {
        let frame = board.read_frame().unwrap();
        commands.clear();
        match tick {
            // Followed as given: slowed to the bound, the step would not make the bounds bind.
            30 => commands.push(Command::SetParam(P::MPC_REF_SPEED, 0.0)),
            40 => commands.push(Command::Arm),
            1_000 => commands.push(Command::SetMode(Mode::Lqr)),
            1_400 => {
                commands.push(Command::SetMode(Mode::Track));
                commands.push(Command::SetReference(step));
            }
            _ => {}
        }
        // Mode changes build nothing in the tick either, but the first ticks after arming
        // (gyro calibration ends) and each switch are counted too: only warm-up is skipped.
        let counting = tick >= 20;
        let before = ALLOCATIONS.load(Ordering::Relaxed);
        COUNTING.with(|c| c.set(counting));
        let out = core.tick(&frame, &commands);
        COUNTING.with(|c| c.set(false));
        let allocated = ALLOCATIONS.load(Ordering::Relaxed) - before;
        if allocated > 0 {
            allocations_by_mode.push((tick, core.mode(), allocated));
        }
        counted += usize::from(counting);
        if let Some(step) = core.last_mpc(Plane::Y)
            && step.time_us == frame.time_us
            && step.kind == SolveKind::LeastDistance
        {
            constrained += 1;
        }
        board.write_command(&out.motor).unwrap();
    }
    assert_eq!(core.mode(), Mode::Track, "still tracking");
    assert!(constrained >= 5, "only {constrained} constrained solves");
    assert!(counted > 3_900);
    assert!(
        allocations_by_mode.is_empty(),
        "ticks that allocated (tick, mode, allocations): {allocations_by_mode:?}"
    );
}

#[test]
fn the_hub_takes_and_publishes_without_allocating() {
    let plant = tests::plant_at([0.0, 0.0], 1);
    let mut core = autopilot::Core::new(autopilot::Params::default());
    let mut board = SimBoard::new(plant);
    let frame = board.read_frame().unwrap();
    let out = core.tick(&frame, &[]);
    let mut hub = Hub::new(64);
    let slow = hub.connect(8);
    let commander = hub.commander();
    let replies: Vec<_> = (0..16)
        .map(|_| commander.send(Command::GcsHeartbeat).unwrap())
        .collect();
    let sample = Sample::Tick(TickSample {
        telemetry: out.telemetry,
        sensors: frame.status,
        tick_us: 1.0,
        budget_us: 5000.0,
        board: Default::default(),
        frame,
        motor: out.motor,
        mpc: [None; 2],
    });
    let event = Sample::Event(RunEvent::Core {
        t_us: frame.time_us,
        event: Event::Refused(Command::Arm, "arm first"),
    });

    let before = ALLOCATIONS.load(Ordering::Relaxed);
    COUNTING.with(|c| c.set(true));
    let mut answered = 0;
    while let Some(request) = hub.next_request() {
        if let Some(reply) = request.reply {
            answered += usize::from(reply.try_send(Outcome::Accepted).is_ok());
        }
    }
    for _ in 0..100 {
        hub.publish(&sample);
        hub.publish(&event);
    }
    COUNTING.with(|c| c.set(false));
    let allocated = ALLOCATIONS.load(Ordering::Relaxed) - before;

    assert_eq!(allocated, 0, "the hub allocated {allocated} times");
    assert_eq!(answered, 16);
    assert!(
        replies
            .iter()
            .all(|r| r.try_recv() == Ok(Outcome::Accepted))
    );
    assert_eq!(slow.samples.len(), 8, "the slow client's queue is full");
    assert_eq!(slow.dropped(), 192, "the rest was dropped and counted");
}
