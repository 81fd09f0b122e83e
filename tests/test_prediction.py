"""Trajectory prediction (paper Section IV): the transition network, its samples and files, the online predictors
(baselines, frozen and adapted network), uncertainty radii and metrics."""

from __future__ import annotations

import io
import json
import math
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from workmate.errors import ConfigError, WorkmateError
from workmate.perception.frame import PoseFrame
from workmate.prediction.data import LabeledTrajectory, TrajectorySamples, interpolate_valid, make_samples
from workmate.prediction.modelfile import load_trajectory_model, save_trajectory_model
from workmate.prediction.net import TrajectoryModel, TrajectoryNet
from workmate.prediction.predictors import (
    DEFAULT_ADAPTATION,
    DEFAULT_RADIUS_SPEED,
    ConstantAcceleration,
    ConstantPosition,
    ConstantVelocity,
    NetworkPredictor,
    Prediction,
    PredictionError,
    calibrate_radius,
    collect_predictions,
    coverage,
    displacement_errors,
    run_predictor,
)
from workmate.prediction.rls import RLSConfig, rls_step
from workmate.prediction.spec import TrajectoryModelError, TrajectorySpec, encode_input
from workmate.prediction.training import mean_displacement_error, train_trajectory_model

JOINTS = ("shoulder_right", "elbow_right", "wrist_right")
OBJECTS = {"a": (0.10, 0.40, -0.20), "b": (-0.20, 0.45, -0.30), "c": (0.35, 0.30, -0.25)}
HOME = np.array([0.05, 0.15, -0.40])
MOTIONS = ("reach", "return", "hold")
SPEC = TrajectorySpec(motions=MOTIONS, objects=tuple(OBJECTS))
#: Small, fast training settings for the synthetic family below.
FAST: dict[str, Any] = {"epochs": 25, "batch_size": 128}


def reaching(
    rng: np.random.Generator,
    duration: float = 30.0,
    rate: float = 30.0,
    time_scale: float = 1.0,
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> LabeledTrajectory:
    """A person reaching from a home position to one of three objects and back, in minimum-jerk strokes of about
    1 s (``time_scale`` times that, pauses too), labelled reach / hold / return and with the target object.

    The shoulder stays put (a few cm from episode to episode), the elbow follows the wrist; the objects lie at
    ``OBJECTS + offset`` relative to the shoulder (metres).
    """
    S = np.array([0.0, 0.0, 1.3]) + rng.normal(0, 0.05, 3) * [1, 1, 0]
    segments = []  # (start, end, from, to, motion, object)
    t, p = 0.0, HOME.copy()
    while t < duration + 3:
        for motion, obj in (("hold", None), ("reach", str(rng.choice(list(OBJECTS)))), ("hold", ""), ("return", None)):
            if motion == "hold":
                D, target = rng.uniform(0.3, 1.2) * time_scale, p
                obj = obj if obj is None else segments[-1][5]
            else:
                D = time_scale * rng.uniform(0.85, 1.15)
                end = OBJECTS[obj] + np.asarray(offset) if obj is not None else HOME
                target = end + rng.normal(0, 0.02, 3)
            segments.append((t, t + D, p, target, motion, obj))
            t, p = t + D, target
    T = np.arange(0.0, duration, 1.0 / rate)
    W = np.empty((len(T), 3))
    motions, objects = [], []
    i = 0
    for k, tk in enumerate(T):
        while segments[i][1] <= tk:
            i += 1
        a, b, A, B, motion, obj = segments[i]
        s = (tk - a) / (b - a)
        W[k] = A + (B - A) * (10 * s**3 - 15 * s**4 + 6 * s**5)
        motions.append(motion)
        objects.append(obj)
    E = 0.5 * W + np.array([0.08, -0.05, -0.12]) - 0.2 * np.linalg.norm(W, axis=1, keepdims=True) * [0, 0, 1]
    P = np.stack([np.broadcast_to(S, W.shape), S + E, S + W], axis=1)
    return LabeledTrajectory(t=T, joints=JOINTS, positions=P, motion=tuple(motions), object=tuple(objects))


def polynomial(coeffs: list[np.ndarray[Any, Any]], t: np.ndarray[Any, Any]) -> np.ndarray[Any, Any]:
    """Positions (T, J, 3) = sum_k coeffs[k] t^k, each coefficient (J, 3)."""
    out: np.ndarray[Any, Any] = sum(c[None] * t[:, None, None] ** k for k, c in enumerate(coeffs))  # type: ignore[assignment]
    return out


def feed(predictor: Any, t: np.ndarray[Any, Any], P: np.ndarray[Any, Any]) -> Prediction | None:
    for k in range(len(t)):
        predictor.observe(t[k], P[k])
    out: Prediction | None = predictor.predict()
    return out


@pytest.fixture(scope="module")
def data() -> dict[str, list[LabeledTrajectory]]:
    rng = np.random.default_rng(0)
    return {
        "train": [reaching(rng) for _ in range(12)],
        "valid": [reaching(rng) for _ in range(3)],
        "calib": [reaching(rng) for _ in range(4)],
        "test": [reaching(rng, duration=20) for _ in range(4)],
        "new_person": [reaching(rng, duration=40, time_scale=1.4) for _ in range(2)],
    }


@pytest.fixture(scope="module")
def model(data: dict[str, list[LabeledTrajectory]]) -> TrajectoryModel:
    train = make_samples(data["train"], SPEC, stride=2)
    valid = make_samples(data["valid"], SPEC, stride=3)
    return train_trajectory_model(train, valid=valid, seed=0, **FAST)


# ---------------------------------------------------------------------------------------------------- spec, samples


def test_spec_defaults_and_validation() -> None:
    spec = TrajectorySpec()
    assert spec.joints == JOINTS and spec.reference == "wrist_right" and spec.rate == 10.0
    np.testing.assert_allclose(spec.history_offsets, np.arange(-9, 1) * 0.1, atol=1e-15)
    np.testing.assert_allclose(spec.horizon_offsets, np.arange(1, 11) * 0.1, atol=1e-15)
    assert spec.input_size == 90 and spec.output_size == 90
    assert SPEC.input_size == 90 + 3 + 3
    for bad in (
        {"reference": "hand_left"},
        {"rate": 0.0},
        {"rate": math.nan},
        {"history": 0},
        {"horizon": 1.5},
        {"joints": ()},
        {"joints": ("a", "a")},
        {"motions": "reach"},
    ):
        with pytest.raises(ConfigError):
            TrajectorySpec(**bad)


def test_interpolate_valid_is_exact_on_lines_and_never_bridges_long_gaps() -> None:
    t = np.array([0.0, 0.1, 0.2, 0.5, 0.6])
    P = np.stack([t, 2 * t, -t], axis=1)[:, None, :] * np.array([1.0, 3.0])[None, :, None]  # (5, 2, 3)
    valid = np.ones((5, 2), dtype=bool)
    valid[1, 1] = False
    tq = np.array([-0.01, 0.0, 0.05, 0.15, 0.3, 0.55, 0.6, 0.61])
    out = interpolate_valid(t, P, valid, tq, max_gap=0.25)
    expected = np.stack([tq, 2 * tq, -tq], axis=1)[:, None, :] * np.array([1.0, 3.0])[None, :, None]
    ok = np.isfinite(out).all(axis=2)
    # before the start, in the 0.3 s gap, after the end: NaN; joint 1's 0.2 s gap is bridged
    F, T = [False] * 2, [True] * 2
    assert ok.tolist() == [F, T, T, T, F, T, T, F]
    np.testing.assert_allclose(out[ok], expected[ok], atol=1e-15)
    assert not np.isfinite(interpolate_valid(t, P, valid, tq, max_gap=0.15)[2:4, 1]).any()


def test_make_samples_resamples_any_rate_to_the_model_rate() -> None:
    """A trajectory linear in time gives the same (exact) samples at 30 Hz and at an irregular 47 Hz."""
    rng = np.random.default_rng(3)
    coeffs = [rng.normal(size=(3, 3)), rng.normal(size=(3, 3))]
    trajs = []
    for t in (np.arange(0.0, 3.0, 1 / 30), np.cumsum(rng.uniform(0.015, 0.027, 140))):
        P = polynomial(coeffs, t)
        n = len(t)
        motion = ("reach",) * n
        trajs.append(LabeledTrajectory(t, JOINTS, P, motion, (None,) * (n // 2) + ("b",) * (n - n // 2)))
    S = make_samples(trajs, SPEC)
    assert len(S) > 0 and set(S.source.tolist()) == {0, 1}
    for i in range(len(S)):
        t0, traj = S.t0[i], trajs[S.source[i]]
        k = int(np.flatnonzero(traj.t == t0)[0])
        assert t0 - 0.9 >= traj.t[0] - 1e-12 and t0 + 1.0 <= traj.t[-1] + 1e-12
        truth = polynomial(coeffs, np.array([t0]))[0]
        hist = polynomial(coeffs, t0 + SPEC.history_offsets) - truth[2]
        fut = polynomial(coeffs, t0 + SPEC.horizon_offsets) - truth[2]
        np.testing.assert_allclose(S.X[i, :90], hist.reshape(-1), atol=1e-12)
        np.testing.assert_allclose(S.Y[i], fut.reshape(-1), atol=1e-12)
        assert S.X[i, 87:90].tolist() == [0.0, 0.0, 0.0]  # the reference joint, now, relative to itself
        onehot_obj = [0.0, 0.0, 0.0] if traj.object[k] is None else [0.0, 1.0, 0.0]
        assert S.X[i, 90:].tolist() == [1.0, 0.0, 0.0, *onehot_obj]


def test_make_samples_skips_windows_with_long_gaps_and_short_trajectories() -> None:
    t = np.arange(0.0, 4.0, 1 / 30)
    P = polynomial([np.zeros((3, 3)), np.ones((3, 3))], t)
    full = len(make_samples([LabeledTrajectory(t, JOINTS, P, (None,) * len(t), (None,) * len(t))]))
    P[60:70, 1] = np.nan  # a 0.33 s gap of the elbow
    gappy = make_samples([LabeledTrajectory(t, JOINTS, P, (None,) * len(t), (None,) * len(t))])
    assert 0 < len(gappy) < full
    assert np.isfinite(gappy.X).all() and np.isfinite(gappy.Y).all()
    # no sample window contains t[60..69]
    lo, hi = gappy.t0 - 0.9, gappy.t0 + 1.0
    assert not np.any((lo < t[70]) & (hi > t[59]))
    short = np.arange(0.0, 1.5, 1 / 30)
    assert len(make_samples([LabeledTrajectory(short, JOINTS, P[: len(short)], (None,) * 45, (None,) * 45)])) == 0


# ---------------------------------------------------------------------------------------------------- network


def torch_forward(model: TrajectoryModel, X: np.ndarray[Any, Any]) -> np.ndarray[Any, Any]:
    """The same network in torch (float64), normalization included, independent of TrajectoryNet."""
    layers: list[torch.nn.Module] = []
    for i, (W, b) in enumerate(zip(model.weights, model.biases, strict=True)):
        lin = torch.nn.Linear(W.shape[1], W.shape[0]).double()
        with torch.no_grad():
            lin.weight.copy_(torch.from_numpy(W.copy()))
            lin.bias.copy_(torch.from_numpy(b.copy()))
        layers += [lin] if i == len(model.weights) - 1 else [lin, torch.nn.Tanh()]
    net = torch.nn.Sequential(*layers)
    z = torch.from_numpy((X - model.input_mean) / model.input_std)
    with torch.no_grad():
        y_n = net(z).numpy()
    out: np.ndarray[Any, Any] = model.output_mean + model.output_std * y_n
    return out


def test_numpy_forward_equals_torch(model: TrajectoryModel, data: dict[str, list[LabeledTrajectory]]) -> None:
    S = make_samples(data["test"][:1], SPEC, stride=5)
    net = TrajectoryNet(model)
    y, phi = net.forward(S.X)
    np.testing.assert_allclose(y, torch_forward(model, S.X), rtol=0, atol=1e-8)
    assert phi.shape == (len(S), 41) and np.all(phi[:, -1] == 1.0)
    # y = theta^T phi with theta = [W_out^T; b_out] (normalization folded in); one sample as a batch of one
    np.testing.assert_allclose(phi @ net.theta, y, atol=1e-12)
    y0, phi0 = net.forward(S.X[0])
    np.testing.assert_allclose(y0, y[0], atol=1e-12)
    np.testing.assert_allclose(phi0, phi[0], atol=1e-12)
    assert model.hidden == (40, 40, 40) and net.n_features == 41
    assert (model.joints, model.rate, model.horizon, model.motions, model.objects) == (
        JOINTS,
        10.0,
        10,
        MOTIONS,
        tuple(OBJECTS),
    )


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_adapting_in_metres_is_adapting_the_normalized_output(seed: int) -> None:
    """RLS with one shared gain F is equivariant under y' = a y + c per output: the metric theta that
    TrajectoryNet hands out adapts exactly as [W_out^T; b_out] would on the normalized outputs."""
    rng = np.random.default_rng(seed)
    p, m = 6, 4
    a, c = rng.uniform(0.1, 3.0, m), rng.normal(0, 1, m)
    theta_n = rng.normal(0, 1, (p, m))
    theta_m = theta_n * a
    theta_m[-1] += c
    F_n = F_m = np.eye(p)
    for _ in range(30):
        phi = np.append(np.tanh(rng.normal(0, 1, p - 1)), 1.0)
        y_n = rng.normal(0, 1, m)
        theta_n, F_n = rls_step(theta_n, F_n, phi, y_n, 0.99)
        theta_m, F_m = rls_step(theta_m, F_m, phi, a * y_n + c, 0.99)
    expected = theta_n * a
    expected[-1] += c
    np.testing.assert_allclose(theta_m, expected, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(F_m, F_n, rtol=1e-12)


def test_non_finite_inputs_give_finite_outputs(model: TrajectoryModel) -> None:
    x = np.full(SPEC.input_size, np.nan)
    x[:5] = [np.inf, -np.inf, 1e300, -1e300, 0.0]
    y, phi = TrajectoryNet(model).forward(x)
    assert np.isfinite(y).all() and np.isfinite(phi).all()


def test_training_beats_the_baselines_on_held_out_data(
    model: TrajectoryModel, data: dict[str, list[LabeledTrajectory]]
) -> None:
    assert model.info["best_epoch"] >= 1 and model.info["valid_mde_m"] < 0.05
    errors = {}
    for name, factory in {
        "cp": lambda: ConstantPosition(SPEC),
        "cv": lambda: ConstantVelocity(SPEC),
        "net": lambda: NetworkPredictor(model),
    }.items():
        errors[name] = displacement_errors(*collect_predictions(factory, data["test"], stride=3))
    for metric in ("ade_05s", "fde_05s", "ade_1s", "fde_1s"):
        assert getattr(errors["net"], metric) < 0.7 * getattr(errors["cv"], metric), (metric, errors)
        assert getattr(errors["net"], metric) < 0.7 * getattr(errors["cp"], metric), (metric, errors)
    assert errors["net"].n == errors["cv"].n > 300


def test_label_dropout_teaches_the_unknown_label(
    model: TrajectoryModel, data: dict[str, list[LabeledTrajectory]]
) -> None:
    """Trained without label dropout, the net has never seen the zero vector of "unknown"; with it (the default,
    0.2) it predicts better without labels, at little cost with them."""
    train = make_samples(data["train"], SPEC, stride=2)
    valid = make_samples(data["valid"], SPEC, stride=3)
    no_dropout = train_trajectory_model(train, valid=valid, seed=0, label_dropout=0.0, **FAST)
    assert model.info["label_dropout"] == 0.2 and no_dropout.info["label_dropout"] == 0.0
    unlabelled = [
        LabeledTrajectory(ep.t, ep.joints, ep.positions, (None,) * len(ep), (None,) * len(ep)) for ep in data["test"]
    ]

    def error(m: TrajectoryModel, episodes: list[LabeledTrajectory]) -> float:
        return displacement_errors(*collect_predictions(lambda: NetworkPredictor(m), episodes, stride=3)).ade_1s

    assert error(model, unlabelled) < 0.93 * error(no_dropout, unlabelled)
    assert error(model, data["test"]) < 1.1 * error(no_dropout, data["test"])


def test_same_seed_same_model_and_other_seed_other_model(data: dict[str, list[LabeledTrajectory]]) -> None:
    S = make_samples(data["train"][:2], SPEC, stride=4)
    a, b = (train_trajectory_model(S, epochs=2, seed=7) for _ in range(2))
    c = train_trajectory_model(S, epochs=2, seed=8)
    for A, B, C in zip((*a.weights, *a.biases), (*b.weights, *b.biases), (*c.weights, *c.biases), strict=True):
        assert np.array_equal(A, B)
        assert not np.array_equal(A, C)
    assert a.info == b.info


def test_training_rejects_bad_input(data: dict[str, list[LabeledTrajectory]]) -> None:
    S = make_samples(data["train"][:1], SPEC, stride=10)
    empty = make_samples([], SPEC)
    other = make_samples(data["train"][:1], TrajectorySpec(), stride=10)
    with pytest.raises(ConfigError, match="nothing to train"):
        train_trajectory_model(empty)
    with pytest.raises(ConfigError, match="valid"):
        train_trajectory_model(S, valid=other, epochs=1)
    with pytest.raises(ConfigError, match="epochs"):
        train_trajectory_model(S, epochs=0)
    with pytest.raises(TrajectoryModelError):
        mean_displacement_error(train_trajectory_model(S, epochs=1), other)


# ---------------------------------------------------------------------------------------------------- files


def test_save_load_round_trip(model: TrajectoryModel, tmp_path: Path) -> None:
    path = tmp_path / "m.npz"
    save_trajectory_model(model, path)
    loaded = load_trajectory_model(path)
    assert loaded.spec == model.spec and loaded.info == model.info
    for key in ("input_mean", "input_std", "output_mean", "output_std"):
        assert np.array_equal(getattr(loaded, key), getattr(model, key))
    for A, B in zip((*loaded.weights, *loaded.biases), (*model.weights, *model.biases), strict=True):
        assert np.array_equal(A, B) and A.dtype == np.float64 and not A.flags.writeable
    with np.load(path, allow_pickle=False) as archive:
        assert sorted(archive.files) == sorted(
            ["input_mean", "input_std", "output_mean", "output_std", "metadata"]
            + [f"{c}{i}" for i in range(4) for c in "Wb"]
        )


def _rewrite(src: Path, dst: Path, **changes: Any) -> Path:
    with np.load(src, allow_pickle=False) as archive:
        arrays = {k: archive[k] for k in archive.files}
    for k, v in changes.items():
        if v is None:
            arrays.pop(k)
        else:
            arrays[k] = v
    with dst.open("wb") as f:
        np.savez(f, **arrays)
    return dst


def _forged_member(src: Path, dst: Path, name: str) -> Path:
    """``src`` with member ``name`` replaced by a header declaring 10^12 float64 (8 TB) and 16 bytes of data."""
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(header, {"descr": "<f8", "fortran_order": False, "shape": (10**12,)})
    with zipfile.ZipFile(src) as z:
        members = {n: z.read(n) for n in z.namelist()}
    members[name] = header.getvalue() + bytes(16)
    with zipfile.ZipFile(dst, "w") as z:
        for n, d in members.items():
            z.writestr(n, d)
    return dst


def test_malformed_files_raise_clear_errors(model: TrajectoryModel, tmp_path: Path) -> None:
    good = tmp_path / "good.npz"
    save_trajectory_model(model, good)
    with np.load(good, allow_pickle=False) as archive:
        meta = json.loads(str(archive["metadata"]))
    (tmp_path / "text.npz").write_text("hello")
    (tmp_path / "trunc.npz").write_bytes(good.read_bytes()[:200])
    np.save(tmp_path / "single.npy", np.zeros(3))
    huge_history = {**meta["spec"], "history": 10**9}  # the weights disagree; nothing that size is allocated
    cases: dict[str, tuple[Path, str]] = {
        "missing": (tmp_path / "nope.npz", "no such file"),
        "text": (tmp_path / "text.npz", "not an .npz"),
        "trunc": (tmp_path / "trunc.npz", "corrupt"),
        "no_W2": (_rewrite(good, tmp_path / "a.npz", W2=None), "missing key"),
        "extra": (_rewrite(good, tmp_path / "b.npz", extra=np.zeros(2)), "unexpected key"),
        "dtype": (_rewrite(good, tmp_path / "c.npz", W0=model.weights[0].astype(np.float32)), "float64"),
        "shape": (_rewrite(good, tmp_path / "d.npz", W1=np.zeros((40, 41))), "weights\\[1\\]"),
        "nan": (_rewrite(good, tmp_path / "e.npz", b3=np.full(90, np.nan)), "non-finite"),
        "std": (_rewrite(good, tmp_path / "f.npz", input_std=np.zeros(96)), "input_std"),
        "pickle": (_rewrite(good, tmp_path / "g.npz", W0=np.array([{"a": 1}], dtype=object)), "pickle"),
        "json": (_rewrite(good, tmp_path / "h.npz", metadata=np.array("{not json")), "JSON"),
        "format": (
            _rewrite(good, tmp_path / "i.npz", metadata=np.array(json.dumps({**meta, "version": 9}))),
            "version",
        ),
        "layers": (_rewrite(good, tmp_path / "j.npz", metadata=np.array(json.dumps({**meta, "n_layers": 3}))), "key"),
        "spec": (
            _rewrite(
                good, tmp_path / "k.npz", metadata=np.array(json.dumps({**meta, "spec": {**meta["spec"], "rate": -1}}))
            ),
            "rate",
        ),
        "reference": (
            _rewrite(
                good,
                tmp_path / "l.npz",
                metadata=np.array(json.dumps({**meta, "spec": {**meta["spec"], "reference": "x"}})),
            ),
            "reference",
        ),
        "n_layers bool": (
            _rewrite(good, tmp_path / "m.npz", metadata=np.array(json.dumps({**meta, "n_layers": True}))),
            "'n_layers' is True",
        ),
        "history 10^9": (
            _rewrite(good, tmp_path / "n.npz", metadata=np.array(json.dumps({**meta, "spec": huge_history}))),
            r"input_mean: shape \(96,\) given, \(9000000006,\) expected",
        ),
        "forged header": (_forged_member(good, tmp_path / "o.npz", "W0.npy"), r"key 'W0': the header declares shape"),
    }
    for name, (path, message) in cases.items():
        with pytest.raises(TrajectoryModelError, match=message) as info:
            load_trajectory_model(path)
        assert str(path) in str(info.value), name
        assert isinstance(info.value, WorkmateError) and isinstance(info.value, ValueError)


def test_model_validation_in_memory(model: TrajectoryModel) -> None:
    with pytest.raises(TrajectoryModelError, match="d_out"):
        TrajectoryModel(
            model.spec,
            model.input_mean,
            model.input_std,
            model.output_mean,
            model.output_std,
            weights=(*model.weights[:-1], np.zeros((89, 40))),
            biases=(*model.biases[:-1], np.zeros(89)),
        )
    with pytest.raises(TrajectoryModelError, match="info"):
        TrajectoryModel(
            model.spec,
            model.input_mean,
            model.input_std,
            model.output_mean,
            model.output_std,
            model.weights,
            model.biases,
            info={"x": math.inf},
        )


# ---------------------------------------------------------------------------------------------------- predictors


def test_prediction_shapes_times_and_history_requirement(model: TrajectoryModel) -> None:
    t = np.arange(0.0, 1.5, 1 / 30)
    P = polynomial([np.arange(9.0).reshape(3, 3), np.ones((3, 3))], t)
    for predictor in (ConstantPosition(), ConstantVelocity(), ConstantAcceleration(), NetworkPredictor(model)):
        assert predictor.joints == JOINTS
        first = None
        for k in range(len(t)):
            predictor.observe(t[k], P[k], "reach", "a")
            pred = predictor.predict()
            if pred is not None and first is None:
                first = t[k]
        assert first is not None and abs(first - 0.9) < 1e-9  # 10 samples 0.1 s apart need 0.9 s of frames
        pred = predictor.predict()
        assert isinstance(pred, Prediction) and pred.t0 == t[-1] and pred.joints == JOINTS
        np.testing.assert_allclose(pred.times, t[-1] + 0.1 * np.arange(1, 11), atol=1e-12)
        np.testing.assert_allclose(pred.horizon, 0.1 * np.arange(1, 11), atol=1e-12)
        assert pred.positions.shape == (10, 3, 3) and np.isfinite(pred.positions).all()
        np.testing.assert_allclose(pred.radius, DEFAULT_RADIUS_SPEED * pred.horizon)
        assert predictor.predict() is pred  # no new frame: the same prediction
        predictor.reset()
        assert predictor.predict() is None


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), degree=st.sampled_from([0, 1, 2]))
def test_baselines_are_exact_on_polynomials_of_their_degree(seed: int, degree: int) -> None:
    """Constant position on a still arm, constant velocity on a line (both fed at an irregular rate around 30 Hz),
    constant acceleration on a parabola (fed at 30 Hz: linear interpolation between frames is exact on lines only,
    so the history samples must fall on frames)."""
    rng = np.random.default_rng(seed)
    coeffs = [rng.normal(0, 1, (3, 3)) for _ in range(degree + 1)]
    start = rng.uniform(0, 10)
    t = start + (np.cumsum(rng.uniform(0.02, 0.045, 60)) if degree < 2 else np.arange(60) / 30)
    P = polynomial(coeffs, t)
    predictor = (ConstantPosition, ConstantVelocity, ConstantAcceleration)[degree]()
    pred = feed(predictor, t, P)
    assert pred is not None
    np.testing.assert_allclose(pred.positions, polynomial(coeffs, pred.times), rtol=0, atol=1e-9)
    if degree > 0:  # and a lower-degree predictor is not exact
        lower = feed((ConstantPosition, ConstantVelocity)[degree - 1](), t, P)
        assert lower is not None
        assert np.abs(lower.positions - polynomial(coeffs, lower.times)).max() > 1e-6


def test_baseline_window_and_validation() -> None:
    rng = np.random.default_rng(1)
    t = np.arange(0.0, 2.0, 1 / 30)
    P = polynomial([rng.normal(size=(3, 3)), rng.normal(size=(3, 3))], t)
    pred = feed(ConstantVelocity(window=2), t, P)
    assert pred is not None
    np.testing.assert_allclose(pred.positions, polynomial([P[-1], (P[-1] - P[-4]) / 0.1], pred.horizon), atol=1e-9)
    with pytest.raises(ConfigError, match="window"):
        ConstantAcceleration(window=2)
    with pytest.raises(ConfigError, match="radius"):
        ConstantPosition(radius=np.ones(3))
    with pytest.raises(ConfigError, match="max_gap"):
        ConstantPosition(max_gap=0)
    with pytest.raises(PredictionError, match="shape"):
        ConstantPosition().observe(0.0, np.zeros((4, 3)))


def test_gaps_staleness_and_bad_time_stamps() -> None:
    t = np.arange(0.0, 4.0, 1 / 30)
    P = polynomial([np.zeros((3, 3)), np.ones((3, 3))], t)
    predictor = ConstantVelocity()
    for k in range(len(t)):
        Pk = P[k].copy()
        if 40 <= k < 44:  # 0.13 s without the elbow: bridged
            Pk[1] = np.nan
        if 60 <= k < 70:  # 0.33 s without the wrist: no prediction until the history is whole again
            Pk[2] = np.nan
        predictor.observe(t[k], Pk)
        pred = predictor.predict()
        if 44 <= k < 60:
            assert pred is not None and pred.t0 == t[k]
        if 60 <= k < 65:  # anchored on the last whole frame while it is recent enough (0.2 s)
            assert pred is not None and pred.t0 == t[59]
        if 67 <= k < 97:  # stale, then a history reaching into the gap
            assert pred is None, k
        if k >= 97:  # the oldest history sample on frame 70, the first one after the gap
            assert pred is not None and pred.t0 == t[k], k
    # bad time stamps are ignored and counted; the stream goes on
    for bad_t in (math.nan, math.inf, t[-1], t[-1] - 1.0):
        predictor.observe(bad_t, P[-1])
    assert predictor.stats.frames_ignored == 4 and predictor.stats.frames == len(t) + 4
    predictor.observe(t[-1] + 1 / 30, P[-1] + 1 / 30)
    assert predictor.predict() is not None


def test_high_rate_input_grows_the_buffer_and_stays_exact() -> None:
    t = np.arange(0.0, 3.0, 1 / 400)  # 1200 frames, beyond the initial buffer
    coeffs = [np.ones((3, 3)), np.full((3, 3), -0.5), np.full((3, 3), 0.25)]
    pred = feed(ConstantAcceleration(), t, polynomial(coeffs, t))
    assert pred is not None
    np.testing.assert_allclose(pred.positions, polynomial(coeffs, pred.times), atol=1e-9)


def test_the_buffer_stays_bounded_without_whole_frames() -> None:
    """An elbow lost for a minute: no anchor, no prediction, and the frame buffer does not grow."""
    predictor = ConstantPosition()
    P = np.zeros((3, 3))
    P[1] = np.nan
    for k in range(1800):
        predictor.observe(k / 30, P)
        assert predictor.predict() is None
    assert predictor._n <= predictor._capacity == 256


def test_pose_frames_are_read_by_joint_name() -> None:
    predictor = ConstantPosition()
    names = ("head", *reversed(JOINTS))
    for k in range(40):
        xyz = np.array([[9.0, 9.0, 9.0], [3.0, 3.0, k], [2.0, 2.0, 2.0], [1.0, 1.0, 1.0]])
        predictor.observe_frame(PoseFrame(k / 30, names, xyz, np.ones(4, dtype=bool)))
    pred = predictor.predict()
    assert pred is not None
    np.testing.assert_allclose(pred.positions[0], [[1.0, 1.0, 1.0], [2.0, 2.0, 2.0], [3.0, 3.0, 39.0]])


def test_network_predictor_matches_the_network(
    model: TrajectoryModel, data: dict[str, list[LabeledTrajectory]]
) -> None:
    ep = data["test"][0]
    P = ep.select(JOINTS)
    predictor = NetworkPredictor(model)
    net = TrajectoryNet(model)
    checked = 0
    for k in range(200):
        predictor.observe(ep.t[k], P[k], ep.motion[k], ep.object[k])
        pred = predictor.predict()
        if pred is None:
            continue
        h = predictor.history()
        assert h is not None
        expected, _ = net.predict(h[1], ep.motion[k], ep.object[k])
        np.testing.assert_allclose(pred.positions, expected, atol=1e-12)
        checked += 1
    assert checked > 150
    # unknown labels are the zero vector
    x, _ = encode_input(SPEC, h[1], *SPEC.label_indices("dancing", None))
    assert not x[90:].any()


def test_network_predictor_validation(model: TrajectoryModel) -> None:
    with pytest.raises(ConfigError, match="RLSConfig"):
        NetworkPredictor(model, adapt="yes")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="TrajectoryModel"):
        NetworkPredictor("model.npz")  # type: ignore[arg-type]
    assert NetworkPredictor(model, RLSConfig(lam=1.0)).rls_stats is not None
    assert NetworkPredictor(model).rls_stats is None


def _second_half_errors(factory: Any, episodes: list[LabeledTrajectory]) -> float:
    preds, truths = [], []
    for ep in episodes:
        p, t = run_predictor(factory(), ep)
        half = [i for i, q in enumerate(p) if q.t0 > ep.t[-1] / 2]
        preds += [p[i] for i in half]
        truths += [t[i] for i in half]
    return displacement_errors(preds, truths).ade_1s


def test_adaptation_lowers_the_error_on_a_new_person(
    model: TrajectoryModel, data: dict[str, list[LabeledTrajectory]]
) -> None:
    """A slower person (every stroke and pause 1.4 times as long): RLS-PAA on the output layer adapts to them."""
    frozen = _second_half_errors(lambda: NetworkPredictor(model), data["new_person"])
    adapted = _second_half_errors(lambda: NetworkPredictor(model, DEFAULT_ADAPTATION), data["new_person"])
    assert adapted < 0.9 * frozen, (adapted, frozen)
    predictor = NetworkPredictor(model, DEFAULT_ADAPTATION)
    run_predictor(predictor, data["new_person"][0])
    stats, rls = predictor.stats, predictor.rls_stats
    assert rls is not None and stats.updates == rls.updates > 300  # about one per model period (0.1 s)
    assert stats.updates_rejected == stats.updates_skipped == 0
    adapted_theta = predictor.theta
    assert not np.array_equal(adapted_theta, TrajectoryNet(model).theta)
    predictor.clear_history()  # the same person, a new episode: the adaptation stays
    assert predictor.predict() is None and np.array_equal(predictor.theta, adapted_theta)
    assert predictor.stats.updates == stats.updates
    predictor.reset()  # a new person
    assert predictor.stats.updates == 0
    assert np.array_equal(predictor.theta, TrajectoryNet(model).theta)


def test_bad_frames_neither_crash_nor_enter_the_weights(
    model: TrajectoryModel, data: dict[str, list[LabeledTrajectory]]
) -> None:
    ep = data["new_person"][1]
    P = ep.select(JOINTS)
    predictor = NetworkPredictor(model, DEFAULT_ADAPTATION)

    def step(k: int, positions: Any) -> Prediction | None:
        predictor.observe(ep.t[k], positions, ep.motion[k], ep.object[k])
        return predictor.predict()

    for k in range(150):
        step(k, P[k])
    theta, updates = predictor.theta.copy(), predictor.stats.updates
    assert updates > 0
    # 2 s of lost or garbage frames: nothing whole to anchor on, no target window observable
    garbage = [np.full((3, 3), np.nan), np.array([[np.nan] * 3, [np.inf] * 3, [0.0] * 3]), P[0] * np.nan]
    for k in range(150, 210):
        Pk = garbage[k % 3].copy()
        if k % 2:
            Pk[0] = P[k, 0]  # the shoulder alone
        assert step(k, Pk) is None or k < 156
    assert np.array_equal(predictor.theta, theta)
    assert predictor.stats.updates == updates and predictor.stats.updates_skipped > 0
    # a tracking glitch (the whole arm 5 m away for 0.5 s): predictions go on, the adapter rejects the targets
    for k in range(210, 300):
        step(k, P[k] + (5.0 if 240 <= k < 255 else 0.0))
    assert predictor.stats.updates_rejected > 0
    assert np.isfinite(predictor.theta).all()
    # the stream recovers: valid frames adapt again
    for k in range(300, 400):
        assert step(k, P[k]) is not None
    assert predictor.stats.updates > updates


# ------------------------------------------------------------------------------------------ uncertainty, metrics


def test_calibrated_radius_covers_the_requested_share(
    model: TrajectoryModel, data: dict[str, list[LabeledTrajectory]]
) -> None:
    calib, held_out = data["calib"], data["test"]
    for quantile in (0.8, 0.95):
        radius = calibrate_radius(lambda: NetworkPredictor(model), calib, quantile, stride=2)
        assert radius.shape == (10,) and np.all(np.diff(radius) >= 0) and radius[0] > 0
        preds, truths = collect_predictions(lambda r=radius: NetworkPredictor(model, radius=r), held_out, stride=2)
        assert np.array_equal(preds[0].radius, radius)
        share = coverage(preds, truths)
        assert abs(share - quantile) < 0.06, (quantile, share)
    assert radius[-1] < DEFAULT_RADIUS_SPEED * 1.0 / 5  # far tighter than the uncalibrated bound
    with pytest.raises(ConfigError, match="quantile"):
        calibrate_radius(ConstantPosition, calib, 1.0)


def test_displacement_errors_and_coverage_on_known_values() -> None:
    times = 10.0 + 0.1 * np.arange(1, 11)
    truth = np.zeros((10, 2, 3))
    positions = np.zeros((10, 2, 3))
    positions[:, 0, 0] = 0.01 * np.arange(1, 11)  # joint 0 off by 1 cm per step, joint 1 exact
    radius = np.full(10, 0.045)
    pred = Prediction(10.0, times, ("a", "b"), positions, radius)
    e = displacement_errors([pred, pred], [truth, truth])
    assert e.n == 2
    assert e.ade_05s == pytest.approx(0.03 / 2) and e.fde_05s == pytest.approx(0.05 / 2)
    assert e.ade_1s == pytest.approx(0.055 / 2) and e.fde_1s == pytest.approx(0.1 / 2)
    only_a = displacement_errors([pred], [truth], joints=["a"])
    assert only_a.ade_1s == pytest.approx(0.055) and only_a.fde_05s == pytest.approx(0.05)
    assert coverage([pred], [truth]) == pytest.approx((4 + 10) / 20)
    missing = truth.copy()
    missing[:, 1] = np.nan
    assert displacement_errors([pred], [missing]).fde_1s == pytest.approx(0.1)
    short = Prediction(10.0, times[:3], ("a", "b"), positions[:3], radius[:3])
    assert math.isnan(displacement_errors([short], [truth[:3]]).ade_05s)
    with pytest.raises(PredictionError):
        displacement_errors([pred], [truth[:5]])
    with pytest.raises(PredictionError):
        displacement_errors([pred], [])
    with pytest.raises(PredictionError):
        displacement_errors([pred], [truth], joints=["c"])


def test_samples_validation() -> None:
    with pytest.raises(ConfigError):
        TrajectorySamples(SPEC, np.zeros((3, 5)), np.zeros((3, 90)), np.zeros(3), np.zeros(3, dtype=np.int64))
    t = np.arange(3.0)
    with pytest.raises(ConfigError, match="increasing"):
        LabeledTrajectory(t[::-1], JOINTS, np.zeros((3, 3, 3)), (None,) * 3, (None,) * 3)
    with pytest.raises(ConfigError, match="labels"):
        LabeledTrajectory(t, JOINTS, np.zeros((3, 3, 3)), (None,) * 2, (None,) * 3)
    with pytest.raises(ConfigError, match="no joint"):
        make_samples([LabeledTrajectory(t, ("a", "b", "c"), np.zeros((3, 3, 3)), (None,) * 3, (None,) * 3)])


def test_the_hand_rides_on_the_predicted_wrist_into_the_predicted_capsules() -> None:
    from workmate.control.safety import _predicted_capsules
    from workmate.prediction.predictors import Prediction, with_rigid_joints

    H = 3
    joints = ("shoulder_right", "elbow_right", "wrist_right")
    positions = np.zeros((H, 3, 3))
    positions[:, 2] = [[0.1 * h, 0.0, 1.0] for h in range(1, H + 1)]  # the wrist moves along x
    pred = Prediction(0.0, 0.1 * np.arange(1, H + 1), joints, positions, np.full(H, 0.05))
    tip = np.array([0.0, 0.15, 0.0])
    out = with_rigid_joints(pred, "wrist_right", {"hand_tip_right": tip, "thumb_right": np.array([np.nan, 0, 0])})
    assert out.joints == (*joints, "hand_tip_right")  # a non-finite offset is left out
    np.testing.assert_allclose(out.positions[:, 3], positions[:, 2] + tip)
    assert np.array_equal(out.radius, pred.radius)
    names = _predicted_capsules(out).names
    assert {f"hand_right@{h}" for h in range(H)} <= set(names)
    assert not any(n.startswith("hand_right") for n in _predicted_capsules(pred).names)
    # no anchor, nothing to carry: the prediction as it was
    assert with_rigid_joints(pred, "wrist_left", {"hand_tip_left": tip}) is pred
