"""The human transition model (paper Section IV; Cheng et al., ACC 2019): a feed-forward net over the past second.

Input and output (all positions in metres, times in seconds), for the joints ``spec.joints`` (default shoulder,
elbow and wrist of the right arm) sampled at ``spec.rate`` (default 10 Hz, so ``dt = 0.1 s``):

* the history: ``n = spec.history`` samples (default 10) at ``t0 - (n-1) dt, ..., t0 - dt, t0``, the current one
  included (so 10 samples span 0.9 s of the last second);
* the label of the current action: one-hot motion (``spec.motions``) and one-hot object (``spec.objects``), from
  the recognizer; a zero vector when unknown (None, or a name the model does not know);
* the output: ``H = spec.horizon`` samples (default 10) at ``t0 + dt, ..., t0 + H dt`` (the next second).

History and output are expressed relative to the *current* position of the reference joint ``spec.reference``
(default the right wrist): ``p_rel = p_world - p_world_ref(t0)``, so that the model does not depend on where in
the cell the person stands (the directions stay world directions). The input vector is, in this order,
``x = [p_rel(t0 - (n-1) dt) ... p_rel(t0)`` (each J x 3, joints in ``spec.joints`` order, C order) ``,
onehot(m), onehot(o)]``, of length ``d_in = 3 J n + M + O``; the output ``y`` is
``[p_rel(t0 + dt) ... p_rel(t0 + H dt)]`` of length ``d_out = 3 J H``.

Network (the paper's 3 hidden layers of 40 units, tanh)::

    z   = clip((x - mu_x) / sigma_x, -Z_MAX, Z_MAX), non-finite entries set to 0
    h_1 = tanh(W_1 z + b_1), ..., h_L = tanh(W_L h_{L-1} + b_L)
    phi = [h_L; 1]                                  (p = 41 with 40 units)
    y_n = [W_out^T; b_out]^T phi                     (p, m), m = d_out
    y   = mu_y + sigma_y * y_n  =  theta^T phi       (theta: the output layer with the normalization folded in)

The output layer is linear in ``phi``, so it can be adapted online by RLS-PAA (:mod:`workmate.prediction.rls`);
:class:`TrajectoryNet` hands out ``theta`` in metres (see there why that is the same as adapting ``y_n``).
``mu``/``sigma`` are fitted on the training samples; the one-hot columns keep ``mu = 0, sigma = 1`` (so "unknown"
stays the zero vector), and a constant column (e.g. the reference joint relative to itself) gets ``sigma = 1``.

* Samples (:func:`make_samples`) come from labelled time series of joint positions at any rate: the series is
  resampled to the model's rate by linear interpolation on its time stamps (per joint, over its valid frames,
  never across a gap longer than ``max_gap``); one sample per frame where every model joint is valid.
* Training (:func:`train_trajectory_model`) uses torch on the CPU (MSE on ``y_n``, Adam, mini-batches); the same
  seed and thread count give bit-identical weights; optional model choice on validation samples.
* Run time (:class:`TrajectoryNet`) is numpy only.
* Files (:func:`save_trajectory_model`, :func:`load_trajectory_model`): ``.npz`` of float64 arrays plus a JSON
  metadata string; nothing is pickled and loading validates every key, dtype and shape.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
import numpy.typing as npt

from workmate.errors import ConfigError, WorkmateError
from workmate.perception.frame import finite_rows
from workmate.weightsfile import frozen_float64, load_weights, save_weights

if TYPE_CHECKING:
    import torch

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

#: The arm joints the default model uses (Kinect V2 names, see :mod:`workmate.perception.frame`).
DEFAULT_JOINTS: tuple[str, ...] = ("shoulder_right", "elbow_right", "wrist_right")
#: Positions are relative to the current position of this joint.
DEFAULT_REFERENCE = "wrist_right"
#: Model rate (Hz): samples 0.1 s apart.
DEFAULT_RATE = 10.0
#: Past samples (the current one included) and future samples: 1 s in, 1 s out at 10 Hz (paper Section VI.C).
DEFAULT_HISTORY = 10
DEFAULT_HORIZON = 10
#: The paper's hidden layers (Section VI.C: 3 layers of 40 units).
DEFAULT_HIDDEN: tuple[int, ...] = (40, 40, 40)
#: Interpolation never bridges a gap between valid frames longer than this (s); as GapPolicy.stale_after_s.
DEFAULT_MAX_GAP = 0.2
#: Times closer than this (s) are the same time (a sample time t0 + k dt and a frame time that round apart).
TIME_EPS = 1e-9
#: Normalized inputs are clipped to [-Z_MAX, Z_MAX] standard deviations.
Z_MAX = 100.0
#: A training column whose standard deviation is at most this is treated as constant (sigma = 1).
STD_MIN = 1e-12
#: Largest number of layers a model file may declare.
MAX_LAYERS = 16

FILE_FORMAT = "workmate.trajectory_model"
FILE_VERSION = 1
NORM_KEYS = ("input_mean", "input_std", "output_mean", "output_std")


class TrajectoryModelError(WorkmateError, ValueError):
    """A trajectory model (in memory or in a file) is malformed, or an input does not fit the model.

    Messages from :func:`load_trajectory_model` start with the file's path.
    """


def _names(what: str, names: Sequence[str], allow_empty: bool) -> tuple[str, ...]:
    if isinstance(names, str):
        raise ConfigError(f"{what}: the str {names!r} given, a sequence of names expected")
    out = tuple(names)
    ok = all(isinstance(n, str) and n for n in out) and len(set(out)) == len(out)
    if not ok or (not out and not allow_empty):
        empty = "" if allow_empty else "non-empty "
        raise ConfigError(f"{what}: {list(out)!r} given, a {empty}sequence of distinct non-empty str expected")
    return out


def _int(what: str, value: Any, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < low:
        raise ConfigError(f"{what}: {value!r} given, an int >= {low} expected")
    return int(value)


def _positive(what: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not (math.isfinite(value) and value > 0):
        raise ConfigError(f"{what}: {value!r} given, a finite number > 0 expected")
    return float(value)


@dataclass(frozen=True)
class TrajectorySpec:
    """What a trajectory model reads and writes: joints, reference joint, rate (Hz), history n, horizon H, labels.

    ``motions`` and ``objects`` name the one-hot label inputs (either may be empty: no such input).
    """

    joints: tuple[str, ...] = DEFAULT_JOINTS
    reference: str = DEFAULT_REFERENCE
    rate: float = DEFAULT_RATE
    history: int = DEFAULT_HISTORY
    horizon: int = DEFAULT_HORIZON
    motions: tuple[str, ...] = ()
    objects: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "joints", _names("TrajectorySpec.joints", self.joints, allow_empty=False))
        if self.reference not in self.joints:
            raise ConfigError(
                f"TrajectorySpec.reference: {self.reference!r} given, one of the joints {self.joints} expected"
            )
        object.__setattr__(self, "rate", _positive("TrajectorySpec.rate (Hz)", self.rate))
        object.__setattr__(self, "history", _int("TrajectorySpec.history", self.history, 1))
        object.__setattr__(self, "horizon", _int("TrajectorySpec.horizon", self.horizon, 1))
        object.__setattr__(self, "motions", _names("TrajectorySpec.motions", self.motions, allow_empty=True))
        object.__setattr__(self, "objects", _names("TrajectorySpec.objects", self.objects, allow_empty=True))

    @property
    def dt(self) -> float:
        """Sample period of the model (s)."""
        return 1.0 / self.rate

    @property
    def n_joints(self) -> int:
        """J."""
        return len(self.joints)

    @property
    def reference_index(self) -> int:
        """Index of the reference joint in :attr:`joints`."""
        return self.joints.index(self.reference)

    @property
    def input_size(self) -> int:
        """d_in = 3 J n + M + O."""
        return 3 * self.n_joints * self.history + len(self.motions) + len(self.objects)

    @property
    def output_size(self) -> int:
        """d_out = 3 J H."""
        return 3 * self.n_joints * self.horizon

    @property
    def history_offsets(self) -> FloatArray:
        """Times of the history samples relative to t0 (s): ``-(n-1) dt, ..., 0``."""
        out: FloatArray = np.arange(1 - self.history, 1, dtype=np.float64) * self.dt
        return out

    @property
    def horizon_offsets(self) -> FloatArray:
        """Times of the output samples relative to t0 (s): ``dt, ..., H dt``."""
        out: FloatArray = np.arange(1, self.horizon + 1, dtype=np.float64) * self.dt
        return out

    def label_indices(self, motion: str | None, obj: str | None) -> tuple[int, int]:
        """Indices of the motion and object in the spec, -1 when None or unknown to the model."""
        m = self.motions.index(motion) if motion in self.motions else -1
        o = self.objects.index(obj) if obj in self.objects else -1
        return m, o


def encode_input(
    spec: TrajectorySpec, history: npt.ArrayLike, motion: npt.ArrayLike, obj: npt.ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """The network input x and the origin ``p_world_ref(t0)``.

    ``history``: world positions (m) ``(n, J, 3)`` or a batch ``(N, n, J, 3)``, oldest first, the last sample at
    t0; ``motion``, ``obj``: label indices (int, or (N,) ints), -1 for unknown. Returns ``x`` (d_in,) or
    (N, d_in) and the origin (3,) or (N, 3).
    """
    P = np.asarray(history, dtype=np.float64)
    single = P.ndim == 3
    if single:
        P = P[None]
    n, J = spec.history, spec.n_joints
    if P.ndim != 4 or P.shape[1:] != (n, J, 3):
        raise TrajectoryModelError(f"history: shape {np.shape(history)} given, ({n}, {J}, 3) or (N, {n}, {J}, 3)")
    N = P.shape[0]
    origin = P[:, -1, spec.reference_index, :]
    # p_rel = p_world - p_world_ref(t0)
    rel = (P - origin[:, None, None, :]).reshape(N, -1)
    M, n_obj = len(spec.motions), len(spec.objects)
    labels = np.zeros((N, M + n_obj))
    m = np.broadcast_to(np.asarray(motion, dtype=np.int64), (N,))
    o = np.broadcast_to(np.asarray(obj, dtype=np.int64), (N,))
    rows = np.arange(N)
    known = (m >= 0) & (m < M)
    labels[rows[known], m[known]] = 1.0
    known = (o >= 0) & (o < n_obj)
    labels[rows[known], M + o[known]] = 1.0
    x = np.concatenate([rel, labels], axis=1)
    if single:
        return x[0], origin[0]
    return x, origin


def decode_output(spec: TrajectorySpec, y: npt.ArrayLike, origin: npt.ArrayLike) -> FloatArray:
    """World positions (m) ``(H, J, 3)`` (or ``(N, H, J, 3)``) from an output y (d_out,) and the origin (3,)."""
    Y = np.asarray(y, dtype=np.float64)
    shape = (*Y.shape[:-1], spec.horizon, spec.n_joints, 3)
    o = np.asarray(origin, dtype=np.float64)
    out: FloatArray = Y.reshape(shape) + o[..., None, None, :]
    return out


@dataclass(frozen=True, eq=False)
class TrajectoryModel:
    """A trained transition model: layer weights as read-only float64 arrays, normalization and metadata.

    ``weights[l]`` (out, in) and ``biases[l]`` (out,) in torch's ``nn.Linear`` layout; every layer but the last
    is followed by tanh, the last (``W_out``, ``b_out``) is the linear output layer. ``input_mean``/``input_std``
    (d_in,) and ``output_mean``/``output_std`` (d_out,) are the normalizations (std > 0). ``info`` records how the
    model was made (values str, int or finite float). Equality is identity.
    """

    spec: TrajectorySpec
    input_mean: FloatArray
    input_std: FloatArray
    output_mean: FloatArray
    output_std: FloatArray
    weights: tuple[FloatArray, ...]
    biases: tuple[FloatArray, ...]
    info: dict[str, str | int | float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.spec, TrajectorySpec):
            raise TrajectoryModelError(f"spec: {type(self.spec).__name__} given, a TrajectorySpec expected")
        for key in NORM_KEYS:
            object.__setattr__(self, key, frozen_float64(key, getattr(self, key), TrajectoryModelError))
        weights = tuple(frozen_float64(f"weights[{i}]", w, TrajectoryModelError) for i, w in enumerate(self.weights))
        biases = tuple(frozen_float64(f"biases[{i}]", b, TrajectoryModelError) for i, b in enumerate(self.biases))
        if not 1 <= len(weights) <= MAX_LAYERS or len(biases) != len(weights):
            raise TrajectoryModelError(
                f"{len(weights)} weight and {len(biases)} bias arrays given, the same number in 1..{MAX_LAYERS}"
            )
        d_in, d_out = self.spec.input_size, self.spec.output_size
        for key, size in zip(NORM_KEYS, (d_in, d_in, d_out, d_out), strict=True):
            if getattr(self, key).shape != (size,):
                raise TrajectoryModelError(f"{key}: shape {getattr(self, key).shape} given, ({size},) expected")
        n_in = d_in
        for i, (W, b) in enumerate(zip(weights, biases, strict=True)):
            n_out = d_out if i == len(weights) - 1 else (W.shape[0] if W.ndim == 2 else -1)
            if W.ndim != 2 or W.shape != (n_out, n_in) or n_out < 1:
                out = f"{d_out} (d_out) for the output layer" if i == len(weights) - 1 else "units >= 1"
                raise TrajectoryModelError(f"weights[{i}]: shape {W.shape} given, (out, {n_in}) expected, out = {out}")
            if b.shape != (n_out,):
                raise TrajectoryModelError(f"biases[{i}]: shape {b.shape} given, ({n_out},) expected")
            n_in = n_out
        for key, arr in [*((k, getattr(self, k)) for k in NORM_KEYS), *_layer_items(weights, biases)]:
            if not np.all(np.isfinite(arr)):
                raise TrajectoryModelError(f"{key}: non-finite values; every weight must be finite")
        for key in ("input_std", "output_std"):
            if not np.all(getattr(self, key) > 0):
                raise TrajectoryModelError(f"{key}: every entry must be > 0")
        object.__setattr__(self, "weights", weights)
        object.__setattr__(self, "biases", biases)
        if not isinstance(self.info, dict):
            raise TrajectoryModelError(f"info: {type(self.info).__name__} given, a dict expected")
        info = dict(self.info)
        for k, v in info.items():
            if not isinstance(k, str) or isinstance(v, bool) or not isinstance(v, str | int | float):
                raise TrajectoryModelError(f"info: entry {k!r}: {v!r}; keys must be str, values str, int or float")
            if isinstance(v, float) and not math.isfinite(v):
                raise TrajectoryModelError(f"info: entry {k!r}: {v!r}; floats must be finite")
        object.__setattr__(self, "info", info)

    @property
    def hidden(self) -> tuple[int, ...]:
        """Units per hidden layer."""
        return tuple(int(W.shape[0]) for W in self.weights[:-1])

    @property
    def joints(self) -> tuple[str, ...]:
        """The joints read and predicted (``spec.joints``)."""
        return self.spec.joints

    @property
    def rate(self) -> float:
        """The model rate (Hz)."""
        return self.spec.rate

    @property
    def horizon(self) -> int:
        """H, the number of predicted samples."""
        return self.spec.horizon

    @property
    def motions(self) -> tuple[str, ...]:
        """The motions of the one-hot label input."""
        return self.spec.motions

    @property
    def objects(self) -> tuple[str, ...]:
        """The objects of the one-hot label input."""
        return self.spec.objects


def _layer_items(weights: Sequence[FloatArray], biases: Sequence[FloatArray]) -> list[tuple[str, FloatArray]]:
    out: list[tuple[str, FloatArray]] = []
    for i, (W, b) in enumerate(zip(weights, biases, strict=True)):
        out += [(f"W{i}", W), (f"b{i}", b)]
    return out


class TrajectoryNet:
    """Numpy forward pass of a :class:`TrajectoryModel` (see the module docstring for the equations).

    The output normalization is folded into the output layer, so that ``y = theta^T phi`` in metres directly::

        theta = [W_out^T diag(sigma_y); b_out^T diag(sigma_y) + mu_y^T]     (p, m)

    This is the ``theta`` that RLS-PAA adapts: RLS with one gain ``F`` shared by all outputs is equivariant under
    a per-output affine map (``y' = a y + c`` gives ``theta' = theta a + c`` on the bias row at every step), so
    adapting in metres is the same as adapting in the normalized space, and errors (the adapter's outlier gate)
    are in metres. Every method takes one input ``(d_in,)`` or a batch ``(N, d_in)``; ``theta``, when given,
    replaces the model's output layer (the adapted one).
    """

    def __init__(self, model: TrajectoryModel) -> None:
        self.model = model
        self.spec = model.spec
        self._mean, self._inv_std = model.input_mean, 1.0 / model.input_std
        self._hidden = [
            (np.ascontiguousarray(W.T), b) for W, b in zip(model.weights[:-1], model.biases[:-1], strict=True)
        ]
        W_out, b_out = model.weights[-1], model.biases[-1]
        # theta = [W_out^T diag(sigma_y); b_out diag(sigma_y) + mu_y]
        theta = np.vstack([W_out.T * model.output_std, (b_out * model.output_std + model.output_mean)[None, :]])
        theta.setflags(write=False)
        self._theta: FloatArray = theta

    @property
    def theta(self) -> FloatArray:
        """The model's (unadapted) output layer in metres, (p, m) (read-only)."""
        return self._theta

    @property
    def n_features(self) -> int:
        """p, the length of ``phi`` (last hidden layer + 1)."""
        return int(self._theta.shape[0])

    def features(self, x: npt.ArrayLike) -> FloatArray:
        """``phi = [h_L; 1]``, (p,) or (N, p)."""
        X = np.asarray(x, dtype=np.float64)
        finite = np.isfinite(X)
        if not finite.all():
            X = np.where(finite, X, self._mean)
        # z = clip((x - mu_x) / sigma_x, -Z_MAX, Z_MAX), a non-finite x counting as mu_x (z = 0)
        h = (X - self._mean) * self._inv_std
        np.clip(h, -Z_MAX, Z_MAX, out=h)
        for W_T, b in self._hidden:
            # h_l = tanh(W_l h_{l-1} + b_l)
            h = h @ W_T
            h += b
            np.tanh(h, out=h)
        phi: FloatArray = np.empty((*h.shape[:-1], h.shape[-1] + 1))
        phi[..., :-1] = h
        phi[..., -1] = 1.0
        return phi

    def forward(self, x: npt.ArrayLike, theta: FloatArray | None = None) -> tuple[FloatArray, FloatArray]:
        """The output y (positions relative to the reference joint, m; (d_out,) or (N, d_out)) and ``phi``."""
        phi = self.features(x)
        # y = theta^T phi
        y: FloatArray = phi @ (self._theta if theta is None else theta)
        return y, phi

    def predict(
        self, history: npt.ArrayLike, motion: str | None, obj: str | None, theta: FloatArray | None = None
    ) -> tuple[FloatArray, FloatArray]:
        """Future world positions (m) ``(H, J, 3)`` from world history ``(n, J, 3)`` and labels; and ``phi``."""
        m, o = self.spec.label_indices(motion, obj)
        x, origin = encode_input(self.spec, history, m, o)
        y, phi = self.forward(x, theta)
        return decode_output(self.spec, y, origin), phi


# ---------------------------------------------------------------------------------------------------- samples


class TrajectoryLike(Protocol):
    """What :func:`make_samples` reads (a :class:`LabeledTrajectory`, or anything with these attributes)."""

    @property
    def t(self) -> Any: ...
    @property
    def joints(self) -> Sequence[str]: ...
    @property
    def positions(self) -> Any: ...
    @property
    def motion(self) -> Any: ...
    @property
    def object(self) -> Any: ...


@dataclass(frozen=True, eq=False)
class LabeledTrajectory:
    """A time series of joint positions with per-frame action labels.

    ``t`` (T,) strictly increasing times (s); ``positions`` (T, J', 3) world positions (m) of ``joints`` (NaN
    where the tracker lost a joint; any superset of the model's joints, in any order); ``motion``, ``object``
    (T,) labels (str, or None / "" for unknown); ``true_positions`` optionally the true positions (T, J', 3) for
    evaluation (the prediction error is measured against them when given, against ``positions`` otherwise).
    """

    t: FloatArray
    joints: tuple[str, ...]
    positions: FloatArray
    motion: tuple[str | None, ...]
    object: tuple[str | None, ...]
    true_positions: FloatArray | None = None

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=np.float64)
        joints = _names("LabeledTrajectory.joints", self.joints, allow_empty=False)
        P = np.asarray(self.positions, dtype=np.float64)
        T = t.shape[0] if t.ndim == 1 else -1
        if t.ndim != 1 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
            raise ConfigError(f"LabeledTrajectory.t: shape {t.shape}; finite, strictly increasing (T,) expected")
        if P.shape != (T, len(joints), 3):
            raise ConfigError(f"LabeledTrajectory.positions: shape {P.shape} given, ({T}, {len(joints)}, 3) expected")
        labels = []
        for name in ("motion", "object"):
            raw = getattr(self, name)
            seq = tuple(None if v is None or v == "" else str(v) for v in raw)
            if len(seq) != T:
                raise ConfigError(f"LabeledTrajectory.{name}: {len(seq)} labels given, {T} (one per frame) expected")
            labels.append(seq)
        truth = None
        if self.true_positions is not None:
            truth = np.asarray(self.true_positions, dtype=np.float64)
            if truth.shape != P.shape:
                raise ConfigError(f"LabeledTrajectory.true_positions: shape {truth.shape} given, {P.shape} expected")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "joints", joints)
        object.__setattr__(self, "positions", P)
        object.__setattr__(self, "motion", labels[0])
        object.__setattr__(self, "object", labels[1])
        object.__setattr__(self, "true_positions", truth)

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @classmethod
    def from_sensed(cls, sensed: Any, truth_as_positions: bool = False) -> LabeledTrajectory:
        """From a :class:`workmate.sim.sensor.SensedTrial` (``t``, ``joints``, ``xyz``, ``true_xyz``, ``motion``,
        ``object``): positions are the sensed ones (noisy, NaN where invalid), or the true ones if
        ``truth_as_positions`` (clean training data); ``true_positions`` are the true ones."""
        return cls(
            t=sensed.t,
            joints=tuple(sensed.joints),
            positions=sensed.true_xyz if truth_as_positions else sensed.xyz,
            motion=tuple(sensed.motion),
            object=tuple(sensed.object),
            true_positions=sensed.true_xyz,
        )

    def select(self, joints: Sequence[str], truth: bool = False) -> FloatArray:
        """Positions (T, len(joints), 3) of ``joints`` (the true ones if ``truth`` and they are given)."""
        missing = [j for j in joints if j not in self.joints]
        if missing:
            raise ConfigError(f"trajectory has no joint(s) {missing}; it has {', '.join(self.joints)}")
        idx = [self.joints.index(j) for j in joints]
        P = self.true_positions if truth and self.true_positions is not None else self.positions
        out: FloatArray = P[:, idx, :]
        return out


def interpolate_valid(
    t: FloatArray, positions: FloatArray, valid: BoolArray, t_query: FloatArray, max_gap: float
) -> FloatArray:
    """Linear interpolation of each joint over its valid frames at ``t_query`` (Q,); NaN where not possible.

    ``t`` (N,) increasing (s), ``positions`` (N, J, 3) (m), ``valid`` (N, J). A query is answered when it falls
    on a valid frame of that joint or between two consecutive valid frames at most ``max_gap`` (s) apart; before
    the first or after the last valid frame (no extrapolation), or inside a longer gap, it is NaN.
    """
    N, J = valid.shape
    if N > 0 and bool(valid.all()):
        return _lerp(t, positions, t_query, max_gap)
    out = np.full((t_query.shape[0], J, 3), np.nan)
    for j in range(J):
        rows = valid[:, j]
        if rows.any():
            out[:, j : j + 1] = _lerp(t[rows], positions[rows, j : j + 1], t_query, max_gap)
    return out


def _lerp(t: FloatArray, P: FloatArray, tq: FloatArray, max_gap: float) -> FloatArray:
    """:func:`interpolate_valid` when every frame is valid (N >= 1); a query within TIME_EPS of a frame counts as
    on it (times built as ``t0 + k dt`` round differently from the frame times)."""
    L = t.shape[0]
    idx = np.searchsorted(t, tq + TIME_EPS, side="right")
    i1 = np.minimum(idx, L - 1)
    i0 = np.maximum(idx - 1, 0)
    t0 = t[i0]
    span = t[i1] - t0
    # p(s) = p_0 + w (p_1 - p_0), w = (s - t_0) / (t_1 - t_0) in [0, 1]   (w = 0 on the last frame: t_1 = t_0)
    w = np.clip((tq - t0) / np.where(span > 0, span, 1.0), 0.0, 1.0)
    P0 = P[i0]
    out: FloatArray = P0 + w[:, None, None] * (P[i1] - P0)
    ok = (idx > 0) & (span <= max_gap) & ((idx < L) | (tq - t0 <= TIME_EPS))
    if not ok.all():
        out[~ok] = np.nan
    return out


@dataclass(frozen=True, eq=False)
class TrajectorySamples:
    """Training samples: raw inputs ``X`` (N, d_in) and outputs ``Y`` (N, d_out) of ``spec`` (see the module
    docstring), with the anchor time ``t0`` (N,) (s) and trajectory index ``source`` (N,) of each."""

    spec: TrajectorySpec
    X: FloatArray
    Y: FloatArray
    t0: FloatArray
    source: IntArray

    def __post_init__(self) -> None:
        X = np.asarray(self.X, dtype=np.float64)
        Y = np.asarray(self.Y, dtype=np.float64)
        N = X.shape[0] if X.ndim == 2 else -1
        if X.shape != (N, self.spec.input_size) or Y.shape != (N, self.spec.output_size):
            raise ConfigError(
                f"TrajectorySamples: X {X.shape}, Y {Y.shape} given, (N, {self.spec.input_size}) and "
                f"(N, {self.spec.output_size}) expected"
            )
        object.__setattr__(self, "X", X)
        object.__setattr__(self, "Y", Y)
        object.__setattr__(self, "t0", np.asarray(self.t0, dtype=np.float64).reshape(N))
        object.__setattr__(self, "source", np.asarray(self.source, dtype=np.int64).reshape(N))

    def __len__(self) -> int:
        return int(self.X.shape[0])


def make_samples(
    trajectories: Sequence[TrajectoryLike],
    spec: TrajectorySpec | None = None,
    *,
    max_gap: float = DEFAULT_MAX_GAP,
    stride: int = 1,
) -> TrajectorySamples:
    """Training samples of ``spec`` (default :class:`TrajectorySpec`) from labelled trajectories at any rate.

    For every ``stride``-th frame k whose model joints are all valid (finite), with t0 = t[k]: the history at
    ``t0 + spec.history_offsets`` and the output at ``t0 + spec.horizon_offsets``, each joint linearly
    interpolated on the time stamps over its valid frames (see :func:`interpolate_valid`; a frame with a NaN
    coordinate is invalid for that joint), and the labels of frame k (a label the spec does not name counts as
    unknown: zero vector). Frames whose windows do not fit inside the trajectory, or cross a gap longer than
    ``max_gap`` (s), give no sample.
    """
    spec = spec if spec is not None else TrajectorySpec()
    max_gap = _positive("max_gap (s)", max_gap)
    stride = _int("stride", stride, 1)
    n, H, J = spec.history, spec.horizon, spec.n_joints
    offsets = np.concatenate([spec.history_offsets, spec.horizon_offsets])
    Xs, Ys, T0s, srcs = [], [], [], []
    for s_i, traj in enumerate(trajectories):
        tr = traj if isinstance(traj, LabeledTrajectory) else _as_labeled(traj)
        P = tr.select(spec.joints)
        valid = finite_rows(P)
        anchors = np.flatnonzero(valid.all(axis=1))[::stride]
        if anchors.size == 0:
            continue
        t0 = tr.t[anchors]
        tq = (t0[:, None] + offsets[None, :]).reshape(-1)
        W = interpolate_valid(tr.t, P, valid, tq, max_gap).reshape(len(anchors), n + H, J, 3)
        ok = np.isfinite(W).all(axis=(1, 2, 3))
        if not ok.any():
            continue
        W, anchors, t0 = W[ok], anchors[ok], t0[ok]
        m = np.array([spec.label_indices(tr.motion[k], None)[0] for k in anchors], dtype=np.int64)
        o = np.array([spec.label_indices(None, tr.object[k])[1] for k in anchors], dtype=np.int64)
        X, origin = encode_input(spec, W[:, :n], m, o)
        # y = p_rel of the future samples, relative to the current reference joint
        Y = (W[:, n:] - origin[:, None, None, :]).reshape(len(anchors), -1)
        Xs.append(X)
        Ys.append(Y)
        T0s.append(t0)
        srcs.append(np.full(len(anchors), s_i, dtype=np.int64))
    if not Xs:
        return TrajectorySamples(
            spec, np.zeros((0, spec.input_size)), np.zeros((0, spec.output_size)), np.zeros(0), np.zeros(0, np.int64)
        )
    return TrajectorySamples(spec, np.concatenate(Xs), np.concatenate(Ys), np.concatenate(T0s), np.concatenate(srcs))


def _as_labeled(traj: TrajectoryLike) -> LabeledTrajectory:
    return LabeledTrajectory(
        t=np.asarray(traj.t),
        joints=tuple(traj.joints),
        positions=np.asarray(traj.positions),
        motion=tuple(traj.motion),
        object=tuple(traj.object),
    )


# ---------------------------------------------------------------------------------------------------- training


def _fit_normalization(A: FloatArray, fixed_from: int | None = None) -> tuple[FloatArray, FloatArray]:
    """Mean and std per column; std = 1 for a constant column; columns from ``fixed_from`` on keep (0, 1)."""
    mean = A.mean(axis=0)
    std = A.std(axis=0)
    std = np.where(std > STD_MIN, std, 1.0)
    if fixed_from is not None:
        mean[fixed_from:] = 0.0
        std[fixed_from:] = 1.0
    return mean, std


def mean_displacement_error(model: TrajectoryModel, samples: TrajectorySamples) -> float:
    """Mean over samples, horizon steps and joints of ``||p_hat - p||`` (m), the network frozen."""
    if samples.spec != model.spec:
        raise TrajectoryModelError(f"samples of {samples.spec} given to a model of {model.spec}")
    if len(samples) == 0:
        raise TrajectoryModelError("no samples to measure the error on")
    y, _ = TrajectoryNet(model).forward(samples.X)
    d = (y - samples.Y).reshape(len(samples), -1, 3)
    return float(np.linalg.norm(d, axis=2).mean())


def _model_from_torch(
    net: torch.nn.Sequential,
    spec: TrajectorySpec,
    norm: tuple[FloatArray, FloatArray, FloatArray, FloatArray],
) -> TrajectoryModel:
    import torch

    linears = [m for m in net if isinstance(m, torch.nn.Linear)]
    weights = tuple(m.weight.detach().numpy().astype(np.float64) for m in linears)
    biases = tuple(m.bias.detach().numpy().astype(np.float64) for m in linears)
    return TrajectoryModel(spec, *norm, weights=weights, biases=biases)


def build_torch_net(d_in: int, hidden: Sequence[int], d_out: int) -> torch.nn.Sequential:
    """The torch network of a model: Linear + tanh per hidden layer, then a linear output layer (float32)."""
    import torch

    layers: list[torch.nn.Module] = []
    n_in = d_in
    for units in hidden:
        layers += [torch.nn.Linear(n_in, units), torch.nn.Tanh()]
        n_in = units
    layers.append(torch.nn.Linear(n_in, d_out))
    return torch.nn.Sequential(*layers)


def train_trajectory_model(
    samples: TrajectorySamples,
    *,
    hidden: Sequence[int] = DEFAULT_HIDDEN,
    epochs: int = 60,
    lr: float = 3e-3,
    batch_size: int = 128,
    weight_decay: float = 0.0,
    label_dropout: float = 0.2,
    seed: int = 0,
    valid: TrajectorySamples | None = None,
    threads: int = 1,
    description: str = "",
) -> TrajectoryModel:
    """Train the transition model on samples from :func:`make_samples`.

    Loss: the mean squared error of the normalized output ``y_n`` (see the module docstring; normalization fitted
    on ``samples``); Adam with learning rate ``lr`` (cosine-annealed to 0 over the epochs) and ``weight_decay``;
    shuffled mini-batches of ``batch_size``. ``hidden``: units per hidden layer (the paper's 3 x 40).

    ``label_dropout``: in each batch, each sample's motion one-hot and (independently) object one-hot is zeroed
    with this probability, so that the model also learns to predict without a label (the recognizer's "unknown",
    or before its first answer). On simulated desktop-assembly workers (S1..S8, wrist ADE at 1 s, cm), trained
    with 0 / 0.2 / 0.5: with true labels 3.56 / 3.65 / 3.75, without labels 10.2 / 4.86 / 4.52 (constant position:
    7.34). With 0, "unknown" is far outside the training data.

    ``valid``: samples of the same spec for model choice: after each epoch the mean displacement error
    (:func:`mean_displacement_error`, m) is measured on them and the best epoch's weights (the first, on ties) are
    returned; ``info`` records ``best_epoch`` and ``valid_mde_m``. Without ``valid`` the last epoch's weights are
    returned.

    Deterministic: torch's RNG is seeded with ``seed`` inside :func:`torch.random.fork_rng` (the caller's state is
    untouched), batches come from ``numpy.random.default_rng(seed)``, torch runs on ``threads`` threads (restored
    afterwards): the same arguments give bit-identical weights.
    """
    import torch

    spec = samples.spec
    hidden_t = tuple(_int("hidden[i]", h, 1) for h in hidden)
    epochs = _int("epochs", epochs, 1)
    batch_size = _int("batch_size", batch_size, 1)
    threads = _int("threads", threads, 1)
    lr = _positive("lr", lr)
    if isinstance(weight_decay, bool) or not (isinstance(weight_decay, int | float) and 0 <= weight_decay < math.inf):
        raise ConfigError(f"weight_decay: {weight_decay!r} given, a finite number >= 0 expected")
    if isinstance(label_dropout, bool) or not (isinstance(label_dropout, int | float) and 0 <= label_dropout <= 1):
        raise ConfigError(f"label_dropout: {label_dropout!r} given, a probability in [0, 1] expected")
    if len(samples) == 0:
        raise ConfigError("samples: none given; nothing to train on (are the trajectories longer than 2 s?)")
    if not (np.all(np.isfinite(samples.X)) and np.all(np.isfinite(samples.Y))):
        raise ConfigError("samples: non-finite values in X or Y")
    if valid is not None:
        if valid.spec != spec:
            raise ConfigError(f"valid: samples of {valid.spec} given, {spec} (the training spec) expected")
        if len(valid) == 0:
            raise ConfigError("valid: no samples; nothing to choose a model on")

    n_pos = 3 * spec.n_joints * spec.history
    n_motions, n_labels = len(spec.motions), len(spec.motions) + len(spec.objects)
    norm = (*_fit_normalization(samples.X, fixed_from=n_pos), *_fit_normalization(samples.Y))
    Z = ((samples.X - norm[0]) / norm[1]).astype(np.float32)
    Yn = ((samples.Y - norm[2]) / norm[3]).astype(np.float32)
    N = len(samples)
    rng = np.random.default_rng(seed)

    old_threads = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(seed)
            net = build_torch_net(spec.input_size, hidden_t, spec.output_size)
        optimizer = torch.optim.Adam(net.parameters(), lr=lr, weight_decay=weight_decay)
        steps_per_epoch = math.ceil(N / batch_size)
        scheduler = torch.optim.lr_scheduler.CosineAnnealingLR(optimizer, T_max=epochs * steps_per_epoch)
        Zt, Yt = torch.from_numpy(Z), torch.from_numpy(Yn)
        loss_fn = torch.nn.MSELoss()
        best: TrajectoryModel | None = None
        best_error, best_epoch = math.inf, 0
        epoch_loss = math.nan
        for epoch in range(1, epochs + 1):
            order = torch.from_numpy(rng.permutation(N))
            loss_sum = 0.0
            for first in range(0, N, batch_size):
                idx = order[first : first + batch_size]
                zb = Zt[idx]
                if label_dropout > 0 and n_labels > 0:
                    # zero the motion and the object one-hots (normalized: mu = 0, sigma = 1) of some samples
                    drop = rng.random((len(idx), 2)) < label_dropout
                    keep = np.ones((len(idx), spec.input_size), dtype=np.float32)
                    keep[drop[:, 0], n_pos : n_pos + n_motions] = 0.0
                    keep[drop[:, 1], n_pos + n_motions :] = 0.0
                    zb = zb * torch.from_numpy(keep)
                loss = loss_fn(net(zb), Yt[idx])
                optimizer.zero_grad()
                loss.backward()
                optimizer.step()
                scheduler.step()
                loss_sum += float(loss.item()) * len(idx)
            epoch_loss = loss_sum / N
            if valid is not None:
                candidate = _model_from_torch(net, spec, norm)
                error = mean_displacement_error(candidate, valid)
                if error < best_error:
                    best, best_error, best_epoch = candidate, error, epoch
        if best is None:
            best, best_epoch = _model_from_torch(net, spec, norm), epochs
    finally:
        torch.set_num_threads(old_threads)

    info: dict[str, str | int | float] = {
        "trainer": "workmate.prediction.network.train_trajectory_model",
        "torch_version": str(torch.__version__),
        "description": description,
        "seed": seed,
        "epochs": epochs,
        "best_epoch": best_epoch,
        "lr": float(lr),
        "batch_size": batch_size,
        "weight_decay": float(weight_decay),
        "label_dropout": float(label_dropout),
        "threads": threads,
        "n_samples": N,
        "n_sources": int(np.unique(samples.source).size),
        "last_epoch_train_loss": epoch_loss,
    }
    if valid is not None:
        info["n_valid_samples"] = len(valid)
        info["valid_mde_m"] = best_error
    return replace(best, info=info)


# ---------------------------------------------------------------------------------------------------- files


def _spec_to_json(spec: TrajectorySpec) -> dict[str, Any]:
    return {
        "joints": list(spec.joints),
        "reference": spec.reference,
        "rate": spec.rate,
        "history": spec.history,
        "horizon": spec.horizon,
        "motions": list(spec.motions),
        "objects": list(spec.objects),
    }


def save_trajectory_model(model: TrajectoryModel, path: str | Path) -> None:
    """Write ``model`` to ``path`` (exactly that name) as an ``.npz``: float64 arrays ``input_mean``,
    ``input_std``, ``output_mean``, ``output_std``, ``W0``, ``b0``, ..., and ``metadata``, a JSON string (format,
    version, spec, n_layers, info). No pickle."""
    metadata = {
        "format": FILE_FORMAT,
        "version": FILE_VERSION,
        "spec": _spec_to_json(model.spec),
        "n_layers": len(model.weights),
        "info": model.info,
    }
    arrays: dict[str, Any] = {key: getattr(model, key) for key in NORM_KEYS}
    arrays.update(_layer_items(model.weights, model.biases))
    save_weights(path, arrays, metadata)


def load_trajectory_model(path: str | Path) -> TrajectoryModel:
    """Read a model written by :func:`save_trajectory_model`; the file is untrusted input.

    Raises :class:`TrajectoryModelError` naming the file and the problem: no such file, not an ``.npz`` archive,
    a corrupt archive or member, a missing or unexpected key, a wrong dtype or shape, malformed metadata or spec,
    non-finite weights.
    """
    p = Path(path)

    def error(message: str) -> TrajectoryModelError:
        return TrajectoryModelError(f"{p}: {message}")

    def expected(meta: dict[str, Any]) -> set[str]:
        _check_metadata(meta, error)
        return {*NORM_KEYS, *(f"{c}{i}" for i in range(meta["n_layers"]) for c in "Wb")}

    arrays, meta = load_weights(
        p, kind="trajectory model", file_format=FILE_FORMAT, version=FILE_VERSION, expected_keys=expected, error=error
    )
    n_layers = meta["n_layers"]
    s = meta["spec"]
    try:
        spec = TrajectorySpec(
            joints=tuple(s["joints"]),
            reference=s["reference"],
            rate=s["rate"],
            history=s["history"],
            horizon=s["horizon"],
            motions=tuple(s["motions"]),
            objects=tuple(s["objects"]),
        )
    except (ConfigError, TypeError) as exc:
        raise error(f"metadata: spec: {exc}") from exc
    try:
        return TrajectoryModel(
            spec,
            arrays["input_mean"],
            arrays["input_std"],
            arrays["output_mean"],
            arrays["output_std"],
            weights=tuple(arrays[f"W{i}"] for i in range(n_layers)),
            biases=tuple(arrays[f"b{i}"] for i in range(n_layers)),
            info=meta["info"],
        )
    except TrajectoryModelError as exc:
        raise error(str(exc)) from exc


def _check_metadata(meta: dict[str, Any], error: Any) -> None:
    n_layers = meta.get("n_layers")
    if isinstance(n_layers, bool) or not isinstance(n_layers, int) or not 1 <= n_layers <= MAX_LAYERS:
        raise error(f"metadata: 'n_layers' is {n_layers!r}, an int in 1..{MAX_LAYERS} expected")
    if not isinstance(meta.get("info"), dict):
        raise error(f"metadata: 'info' is {meta.get('info')!r}, a JSON object expected")
    spec = meta.get("spec")
    fields_: dict[str, type | tuple[type, ...]] = {"joints": list, "reference": str, "rate": (int, float)}
    fields_ |= {"history": int, "horizon": int, "motions": list, "objects": list}
    if not isinstance(spec, dict) or set(spec) != set(fields_):
        raise error(f"metadata: 'spec' is {spec!r}, a JSON object with keys {sorted(fields_)} expected")
    for name, kind in fields_.items():
        if not isinstance(spec[name], kind) or isinstance(spec[name], bool):
            raise error(f"metadata: spec: {name!r} is {spec[name]!r}, of the wrong JSON type")


#: The trajectory model shipped in the package (``workmate/prediction/models/``).
DEFAULT_TRAJECTORY_MODEL = "desktop_trajectory.npz"


def default_trajectory_model() -> TrajectoryModel:
    """The trajectory model shipped in the package (trained by ``workmate train trajectory --seed 0``)."""
    ref = resources.files("workmate.prediction").joinpath("models", DEFAULT_TRAJECTORY_MODEL)
    with resources.as_file(ref) as path:
        return load_trajectory_model(path)
