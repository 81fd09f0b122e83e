"""Perception: skeleton frames, features, pose sources and the policy for bad frames."""

from workmate.errors import DataNotFoundError
from workmate.perception.card_task import (
    CARD_TASK_RATE_HZ,
    CardClip,
    CardTaskData,
    find_card_task_data,
    load_card_task,
)
from workmate.perception.features import (
    FULL_FEATURES,
    WRIST_FEATURES,
    FeatureExtractor,
    FeatureSpec,
    extract_features,
    feature_spec,
)
from workmate.perception.files import Recording, load_recording, save_recording
from workmate.perception.frame import ARM_JOINTS, FINGER_JOINTS, JOINTS, FrameError, PoseFrame
from workmate.perception.importers import (
    SKELETONS,
    CameraToScene,
    ImportFileError,
    JointMap,
    import_skeleton,
    load_camera_to_scene,
    load_joint_map,
)
from workmate.perception.stream import CleanedFrame, GapPolicy, StreamCleaner, StreamStats, interpolate_gaps

__all__ = [
    "ARM_JOINTS",
    "CARD_TASK_RATE_HZ",
    "FINGER_JOINTS",
    "FULL_FEATURES",
    "JOINTS",
    "SKELETONS",
    "WRIST_FEATURES",
    "CameraToScene",
    "CardClip",
    "CardTaskData",
    "CleanedFrame",
    "DataNotFoundError",
    "FeatureExtractor",
    "FeatureSpec",
    "FrameError",
    "GapPolicy",
    "ImportFileError",
    "JointMap",
    "PoseFrame",
    "Recording",
    "StreamCleaner",
    "StreamStats",
    "extract_features",
    "feature_spec",
    "find_card_task_data",
    "import_skeleton",
    "interpolate_gaps",
    "load_camera_to_scene",
    "load_card_task",
    "load_joint_map",
    "load_recording",
    "save_recording",
]
