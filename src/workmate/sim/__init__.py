"""The simulated world: simulated human workers and the Kinect V2 model (the cell itself is :mod:`workmate.scene`)."""

from workmate.sim.online import OnlineWorker
from workmate.sim.sensor import KinectConfig, SensedTrial, sense
from workmate.sim.worker import (
    MOTIONS,
    SUBJECTS,
    RobotReady,
    StepTiming,
    Subject,
    WorkerTrial,
    simulate_worker,
    subject_by_name,
)

__all__ = [
    "MOTIONS",
    "OnlineWorker",
    "SUBJECTS",
    "KinectConfig",
    "RobotReady",
    "SensedTrial",
    "StepTiming",
    "Subject",
    "WorkerTrial",
    "sense",
    "simulate_worker",
    "subject_by_name",
]
