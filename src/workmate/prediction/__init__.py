"""Trajectory prediction: the transition network, its RLS-PAA adaptation, baselines, uncertainty radius."""

from workmate.prediction.combined import (
    DEFAULT_ETA,
    DEFAULT_LOSS_SPEED,
    DEFAULT_SHARE,
    CombinedPredictor,
    CombinedStats,
)
from workmate.prediction.data import (
    LabeledTrajectory,
    TrajectoryLike,
    TrajectorySamples,
    interpolate_valid,
    make_samples,
)
from workmate.prediction.modelfile import (
    DEFAULT_TRAJECTORY_MODEL,
    default_trajectory_model,
    load_trajectory_model,
    save_trajectory_model,
)
from workmate.prediction.net import TrajectoryModel, TrajectoryNet
from workmate.prediction.predictors import (
    DEFAULT_ADAPTATION,
    ConstantAcceleration,
    ConstantPosition,
    ConstantVelocity,
    DisplacementErrors,
    HistoryPredictor,
    NetworkPredictor,
    Prediction,
    PredictionError,
    Predictor,
    PredictorStats,
    calibrate_radius,
    collect_predictions,
    coverage,
    displacement_errors,
    run_predictor,
)
from workmate.prediction.rls import RLSAdapter, RLSConfig, RLSStats, rls_step
from workmate.prediction.spec import TrajectoryModelError, TrajectorySpec, decode_output, encode_input
from workmate.prediction.training import mean_displacement_error, train_trajectory_model

__all__ = [
    "DEFAULT_ADAPTATION",
    "DEFAULT_ETA",
    "DEFAULT_LOSS_SPEED",
    "DEFAULT_SHARE",
    "DEFAULT_TRAJECTORY_MODEL",
    "CombinedPredictor",
    "CombinedStats",
    "ConstantAcceleration",
    "ConstantPosition",
    "ConstantVelocity",
    "DisplacementErrors",
    "HistoryPredictor",
    "LabeledTrajectory",
    "NetworkPredictor",
    "Prediction",
    "PredictionError",
    "Predictor",
    "PredictorStats",
    "RLSAdapter",
    "RLSConfig",
    "RLSStats",
    "TrajectoryLike",
    "TrajectoryModel",
    "TrajectoryModelError",
    "TrajectoryNet",
    "TrajectorySamples",
    "TrajectorySpec",
    "calibrate_radius",
    "collect_predictions",
    "coverage",
    "decode_output",
    "default_trajectory_model",
    "displacement_errors",
    "encode_input",
    "interpolate_valid",
    "load_trajectory_model",
    "make_samples",
    "mean_displacement_error",
    "rls_step",
    "run_predictor",
    "save_trajectory_model",
    "train_trajectory_model",
]
