//! The in-process simulated board: the plant in lockstep with the autopilot.

use crate::{Board, BoardError, FrameFaults, MotorCommand, Plant, SensorFrame};

/// A plant behind the [`Board`] trait. Reading a frame after writing a command steps the plant
/// one frame period, so the autopilot and the plant advance together at any speed.
pub struct SimBoard {
    plant: Plant,
    started: bool,
    faults: FrameFaults,
}

impl SimBoard {
    /// A board around a plant.
    pub fn new(plant: Plant) -> Self {
        Self {
            plant,
            started: false,
            faults: FrameFaults::none(),
        }
    }

    /// Puts faults into the frames from now on (a clock that goes back, counts that jump).
    pub fn set_faults(&mut self, faults: FrameFaults) {
        self.faults = faults;
    }

    /// The plant, for scenarios that push it.
    pub fn plant_mut(&mut self) -> &mut Plant {
        &mut self.plant
    }
}

impl Board for SimBoard {
    fn read_frame(&mut self) -> Result<SensorFrame, BoardError> {
        // The plant's clock runs on whether or not the last frame was answered; an unanswered
        // frame counts toward the motor timeout.
        if self.started {
            self.plant.step();
        }
        self.started = true;
        let mut frame = self.plant.frame();
        self.faults.apply(&mut frame);
        Ok(frame)
    }

    fn write_command(&mut self, command: &MotorCommand) -> Result<(), BoardError> {
        self.plant.command(command);
        Ok(())
    }

    fn plant(&self) -> Option<&Plant> {
        Some(&self.plant)
    }
}
