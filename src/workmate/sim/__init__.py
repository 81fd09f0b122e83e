"""Simulation: the work cell (scene), simulated human workers, the Kinect V2 model."""

from workmate.errors import SceneFileError
from workmate.sim.online import OnlineWorker
from workmate.sim.scene import BUILTIN_SCENES, Scene, SceneObject, Table, load_scene, scene_from_dict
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
    "BUILTIN_SCENES",
    "MOTIONS",
    "OnlineWorker",
    "SUBJECTS",
    "KinectConfig",
    "RobotReady",
    "Scene",
    "SceneFileError",
    "SceneObject",
    "SensedTrial",
    "StepTiming",
    "Subject",
    "Table",
    "WorkerTrial",
    "load_scene",
    "scene_from_dict",
    "sense",
    "simulate_worker",
    "subject_by_name",
]
