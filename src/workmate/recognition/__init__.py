"""Recognition: the motion classifier (LSTM), the target object filter, open-end DTW, plan inference, and the
per-frame recognizer that chains them (paper Section III)."""

from workmate.recognition.baselines import BASELINES, NearestNeighbour, WindowLogistic, make_baseline
from workmate.recognition.dtw import IncrementalOpenEndDTW, OpenEndMatch, StepPattern, open_end_dtw
from workmate.recognition.evaluate import (
    CrossValidation,
    Evaluation,
    GroupBy,
    MethodScore,
    cross_validate_motion,
    evaluate_motion,
    expand_recordings,
    parse_group_by,
)
from workmate.recognition.motion import (
    MotionClassifier,
    MotionModel,
    MotionModelError,
    default_motion_model,
    frame_accuracy,
    load_motion_model,
    save_motion_model,
    train_motion_model,
)
from workmate.recognition.objects import (
    ObjectEstimate,
    ObjectFilter,
    ObjectFilterConfig,
    bayes_update,
    boltzmann_likelihood,
    boltzmann_values,
)
from workmate.recognition.plan_inference import (
    DEFAULT_BETA,
    PlanEstimate,
    PlanInference,
    PlanInferenceConfig,
    default_beta,
    plan_posterior,
)
from workmate.recognition.recognizer import (
    DEFAULT_REFERENCE_RATE_HZ,
    RecognitionStep,
    Recognizer,
    RecognizerConfig,
    TaskEstimate,
)

__all__ = [
    "BASELINES",
    "CrossValidation",
    "DEFAULT_BETA",
    "DEFAULT_REFERENCE_RATE_HZ",
    "Evaluation",
    "GroupBy",
    "IncrementalOpenEndDTW",
    "MethodScore",
    "MotionClassifier",
    "MotionModel",
    "MotionModelError",
    "NearestNeighbour",
    "ObjectEstimate",
    "ObjectFilter",
    "ObjectFilterConfig",
    "OpenEndMatch",
    "PlanEstimate",
    "PlanInference",
    "PlanInferenceConfig",
    "RecognitionStep",
    "Recognizer",
    "RecognizerConfig",
    "StepPattern",
    "TaskEstimate",
    "WindowLogistic",
    "bayes_update",
    "boltzmann_likelihood",
    "boltzmann_values",
    "cross_validate_motion",
    "default_beta",
    "default_motion_model",
    "evaluate_motion",
    "expand_recordings",
    "frame_accuracy",
    "load_motion_model",
    "make_baseline",
    "open_end_dtw",
    "parse_group_by",
    "plan_posterior",
    "save_motion_model",
    "train_motion_model",
]
