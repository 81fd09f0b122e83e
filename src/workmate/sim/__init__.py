"""The simulated world: simulated human workers, the Kinect V2 model, and simulated trials for training and for the
predictor's calibrated radius (the cell itself is :mod:`workmate.scene`)."""

from workmate.sim.online import OnlineWorker
from workmate.sim.sensor import KinectConfig, SensedTrial, sense
from workmate.sim.trials import calibrated_radius, simulate_sensed, training_subjects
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
    "calibrated_radius",
    "sense",
    "simulate_sensed",
    "simulate_worker",
    "subject_by_name",
    "training_subjects",
]
