"""Judging a motion model on labelled recordings, beside the simple baselines (``workmate evaluate motion``).

Every recording goes through the recognizer's own frame path: :class:`~workmate.perception.stream.StreamCleaner`
(the default :class:`~workmate.perception.stream.GapPolicy`), then
:class:`~workmate.perception.features.FeatureExtractor`; each accepted frame keeps its motion label. On those
frames the LSTM (:class:`~workmate.recognition.motion.MotionClassifier`, streaming from h = c = 0 per recording)
and the two baselines of :mod:`workmate.recognition.baselines` (each predicting, at every frame, from the prefix
seen so far) give one motion per frame. Scores, per method (:class:`MethodScore`):

* ``frame_accuracy``: share of labelled frames whose prediction equals the label;
* ``seen_accuracy``: per recording, the prediction at the last frame seen after 30 / 50 / 100 % of its accepted
  frames (frame ``ceil(f T) - 1``) against the recording's majority label; the share of recordings right;
* per class, over labelled frames: precision, recall and F0.5 = 1.25 P R / (0.25 P + R) (0 where undefined);
* the confusion matrix over labelled frames, ``confusion[i][j]`` = frames of true class i predicted as j.

Cross-validation (:func:`cross_validate_motion`): leave one group out; the LSTM is trained on the other groups by
:func:`workmate.experiments.recognition.train_motion_from_recordings` (the path of ``workmate train motion
--recording``, validated on a seeded 20 % of those groups), the baselines on the same recordings' frames, and all
three are scored on the held-out group; over several training seeds, mean and standard deviation.

Groups (:func:`parse_group_by`): ``name:REGEX`` takes the first capture group (or the whole match) of REGEX
searched in the file name; ``folder`` the name of the folder holding the file; ``person`` is ``folder`` when the
recordings lie in more than one folder, else ``name:^([^_]+)_`` (the file name up to its first ``_``).
"""

from __future__ import annotations

import glob
import math
import re
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from workmate.errors import ConfigError, DataNotFoundError

if TYPE_CHECKING:
    from workmate.perception.features import FeatureSpec
    from workmate.perception.files import Recording
    from workmate.perception.stream import GapPolicy
    from workmate.recognition.motion import MotionModel

IntArray = npt.NDArray[np.int64]
FloatArray = npt.NDArray[np.float64]
#: Shares of each recording seen at which per-recording accuracy is reported.
SEEN = (0.3, 0.5, 1.0)
F_BETA = 0.5
#: The file kinds a folder is searched for.
RECORDING_SUFFIXES = (".npz", ".csv")
GROUP_KINDS = ("name:REGEX", "folder", "person")
#: Methods in report order: the learned model, then the baselines.
MODEL = "lstm"


# ---- inputs: paths and groups (light: no heavy import, so the CLI can refuse first) ----


def expand_recordings(items: Sequence[str | Path]) -> list[Path]:
    """Files, folders (every .npz / .csv below them, recursively) and globs, as sorted unique paths.

    :class:`DataNotFoundError` naming the item when a file does not exist or a folder or glob finds nothing.
    """
    found: dict[Path, None] = {}
    for item in items:
        text = str(item)
        p = Path(text)
        if p.is_dir():
            hits = sorted(q for q in p.rglob("*") if q.suffix.lower() in RECORDING_SUFFIXES and q.is_file())
            if not hits:
                raise DataNotFoundError(f"{text}: folder holds no recording (.npz or .csv)")
        elif p.is_file():
            hits = [p]
        elif glob.has_magic(text):
            hits = sorted(Path(q) for q in glob.glob(text, recursive=True) if Path(q).is_file())
            if not hits:
                raise DataNotFoundError(f"{text}: pattern matches no file")
        else:
            raise DataNotFoundError(f"{text}: no such file or folder")
        for q in hits:
            found.setdefault(q, None)
    if not found:
        raise DataNotFoundError("no recordings given")
    return list(found)


@dataclass(frozen=True)
class GroupBy:
    """How a recording's group (a person) is read from its path; see the module docstring."""

    kind: str
    pattern: str = ""

    def __post_init__(self) -> None:
        if self.kind not in ("name", "folder", "person"):
            raise ConfigError(f"--group-by kind {self.kind!r}: unknown; allowed: {', '.join(GROUP_KINDS)}")
        if self.kind == "name":
            try:
                re.compile(self.pattern)
            except re.error as e:
                raise ConfigError(f"--group-by name:{self.pattern}: not a regular expression ({e})") from None

    def groups(self, paths: Sequence[Path]) -> list[str]:
        """The group of each path; :class:`ConfigError` naming a file the rule gives no group."""
        kind, pattern = self.kind, self.pattern
        if kind == "person":
            multi = len({p.resolve().parent for p in paths}) > 1
            kind, pattern = ("folder", "") if multi else ("name", r"^([^_]+)_")
        out = []
        for p in paths:
            if kind == "folder":
                out.append(p.resolve().parent.name)
                continue
            m = re.search(pattern, p.name)
            if m is None or not (m.group(1) if m.re.groups else m.group(0)):
                raise ConfigError(f"{p}: file name does not match --group-by name:{pattern}; every recording needs a "
                                  "group (a capture group of the pattern, or the whole match)")  # fmt: skip
            out.append(m.group(1) if m.re.groups else m.group(0))
        return out


def parse_group_by(text: str) -> GroupBy:
    """``name:REGEX``, ``folder`` or ``person`` (:class:`ConfigError` otherwise)."""
    if text.startswith("name:"):
        if not text[5:]:
            raise ConfigError("--group-by name: needs a pattern, e.g. 'name:^([^_]+)_'")
        return GroupBy("name", text[5:])
    if text in ("folder", "person"):
        return GroupBy(text)
    raise ConfigError(f"--group-by {text!r}: unknown; allowed: {', '.join(GROUP_KINDS)}")


# ---- frames and scores ----


@dataclass(frozen=True, eq=False)
class LabelledFrames:
    """One recording after the frame policy: features (T, d) of the accepted frames and their labels."""

    source: str
    X: FloatArray
    labels: tuple[str, ...]  # "" where the frame has no label


def labelled_frames(rec: Recording, spec: FeatureSpec, policy: GapPolicy | None = None) -> LabelledFrames:
    """The accepted frames' features and motion labels (:class:`ConfigError` if the recording has no labels)."""
    from workmate.perception.features import FeatureExtractor
    from workmate.perception.stream import StreamCleaner

    if rec.motion is None:
        raise ConfigError(f"{rec.source}: no motion labels; evaluation needs per-frame motion labels (the `motion` "
                          "column or key)")  # fmt: skip
    cleaner, extractor = StreamCleaner(policy), FeatureExtractor(spec)
    xs, ys = [], []
    for k, frame in enumerate(rec.frames()):
        cleaned = cleaner.step(frame)
        if cleaned is None:
            continue
        xs.append(extractor.step(cleaned.frame))
        ys.append(rec.motion[k])
    X = np.array(xs, dtype=np.float64).reshape(len(xs), spec.dim)
    return LabelledFrames(rec.source, X, tuple(ys))


@dataclass(frozen=True)
class ClassScore:
    name: str
    precision: float
    recall: float
    f_half: float
    support: int  # labelled frames of this class


@dataclass(frozen=True)
class MethodScore:
    """The scores of one method on a set of recordings (see the module docstring)."""

    method: str
    frames: int
    recordings: int
    frame_accuracy: float
    seen: tuple[float, ...]
    seen_accuracy: tuple[float, ...]
    classes: tuple[ClassScore, ...]
    confusion: tuple[tuple[int, ...], ...]


def _f_beta(p: float, r: float, beta: float = F_BETA) -> float:
    # F_beta = (1 + beta^2) P R / (beta^2 P + R)
    den = beta**2 * p + r
    return 0.0 if den == 0 else (1 + beta**2) * p * r / den


def majority(labels: Sequence[str]) -> str:
    """The most frequent non-empty label (ties: the first to reach the count), "" if none."""
    counts = Counter(x for x in labels if x)
    return max(counts, key=lambda x: counts[x]) if counts else ""


def score_method(
    method: str, classes: Sequence[str], data: Sequence[LabelledFrames], predictions: Sequence[Sequence[str]]
) -> MethodScore:
    """Scores of per-frame ``predictions`` (one label per accepted frame of each recording) against ``data``."""
    index = {c: i for i, c in enumerate(classes)}
    n_c = len(classes)
    confusion = np.zeros((n_c, n_c), dtype=np.int64)
    right = total = 0
    seen_right = np.zeros(len(SEEN))
    n_rec = 0
    for d, pred in zip(data, predictions, strict=True):
        assert len(pred) == len(d.labels)
        for truth, guess in zip(d.labels, pred, strict=True):
            if truth:
                confusion[index[truth], index[guess]] += 1
                right += truth == guess
                total += 1
        label = majority(d.labels)
        if not label or not len(pred):
            continue
        n_rec += 1
        for i, f in enumerate(SEEN):
            k = max(0, math.ceil(f * len(pred)) - 1)
            seen_right[i] += pred[k] == label
    per_class = []
    for i, c in enumerate(classes):
        tp, col, row = int(confusion[i, i]), int(confusion[:, i].sum()), int(confusion[i].sum())
        p = tp / col if col else 0.0
        r = tp / row if row else 0.0
        per_class.append(ClassScore(c, p, r, _f_beta(p, r), row))
    return MethodScore(
        method=method,
        frames=total,
        recordings=n_rec,
        frame_accuracy=right / total if total else math.nan,
        seen=SEEN,
        seen_accuracy=tuple(float(s / n_rec) if n_rec else math.nan for s in seen_right),
        classes=tuple(per_class),
        confusion=tuple(tuple(int(v) for v in row) for row in confusion),
    )


@dataclass(frozen=True)
class Evaluation:
    """One test set scored by the model and the baselines (``methods[0]`` is the model)."""

    recordings: tuple[str, ...]
    classes: tuple[str, ...]
    methods: tuple[MethodScore, ...]

    def method(self, name: str) -> MethodScore:
        return next(m for m in self.methods if m.method == name)

    def losses(self) -> list[str]:
        """Where the model scores below a baseline: one phrase each (empty when it loses nowhere)."""
        if not self.methods or self.methods[0].method != MODEL:
            return []
        lstm = self.methods[0]
        out = []
        for b in self.methods[1:]:
            for f, a, c in zip(lstm.seen, lstm.seen_accuracy, b.seen_accuracy, strict=True):
                if a < c:
                    out.append(f"below {b.method} at {100 * f:.0f} % seen ({a:.3f} < {c:.3f})")
        return out

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready document; an undefined score (NaN: no labelled frame) is null."""
        methods = [_no_nan(asdict(m)) for m in self.methods]
        return {"recordings": list(self.recordings), "classes": list(self.classes), "methods": methods,
                "model_below_baselines": self.losses()}  # fmt: skip


def _no_nan(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _no_nan(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_no_nan(v) for v in value]
    return value


def _baseline_predictions(
    train: Sequence[LabelledFrames], test: Sequence[LabelledFrames]
) -> list[tuple[str, list[list[str]]]]:
    from workmate.recognition.baselines import BASELINES, make_baseline

    names = tuple(sorted({x for d in train for x in d.labels if x}))
    index = {c: i for i, c in enumerate(names)}
    clips = [(d.X, np.array([index.get(x, -1) for x in d.labels], dtype=np.int64)) for d in train if len(d.X)]
    out = []
    for name in BASELINES:
        b = make_baseline(name).fit(clips)
        preds = [[names[i] for i in b.predict_prefixes(d.X)] if len(d.X) else [] for d in test]
        out.append((name, preds))
    return out


def evaluate_frames(
    model: MotionModel | None,
    test: Sequence[LabelledFrames],
    train: Sequence[LabelledFrames] | None = None,
    *,
    baselines: Sequence[tuple[str, list[list[str]]]] | None = None,
) -> Evaluation:
    """Score the model (if given) and, with ``train``, the baselines fitted on it, on the ``test`` frames
    (``baselines``: their predictions on ``test`` already made, instead of ``train``)."""
    methods: list[tuple[str, list[list[str]]]] = []
    if model is not None:
        from workmate.recognition.motion import MotionClassifier

        clf = MotionClassifier(model)
        methods.append(
            (MODEL, [[model.motions[i] for i in clf.predict(d.X).argmax(1)] if len(d.X) else [] for d in test])
        )
    if baselines is not None:
        methods.extend(baselines)
    elif train is not None:
        methods.extend(_baseline_predictions(train, test))
    if not methods:
        raise ConfigError("nothing to evaluate: give a model, training recordings for the baselines, or both")
    seen_labels = sorted({x for d in test for x in d.labels if x} | {x for _, ps in methods for p in ps for x in p})
    classes = tuple(dict.fromkeys([*(model.motions if model is not None else ()), *seen_labels]))
    scores = tuple(score_method(name, classes, test, preds) for name, preds in methods)
    return Evaluation(tuple(d.source for d in test), classes, scores)


def spec_of_model(model: MotionModel) -> FeatureSpec:
    """The feature set the model's feature names spell (:class:`ConfigError` if no extractor makes them)."""
    from workmate.perception.features import spec_from_names

    return spec_from_names(model.feature_names)


def _load(paths: Sequence[Path], spec: FeatureSpec, policy: GapPolicy | None) -> list[LabelledFrames]:
    from workmate.perception.files import load_recording

    return [labelled_frames(load_recording(p), spec, policy) for p in paths]


def evaluate_motion(
    model: MotionModel,
    paths: Sequence[Path],
    *,
    train_paths: Sequence[Path] | None = None,
    policy: GapPolicy | None = None,
) -> Evaluation:
    """Score ``model`` on the recordings ``paths``; the baselines beside it when ``train_paths`` are given."""
    spec = spec_of_model(model)
    test = _load(paths, spec, policy)
    train = _load(train_paths, spec, policy) if train_paths else None
    return evaluate_frames(model, test, train)


@dataclass(frozen=True)
class Fold:
    group: str
    train: int  # recordings trained on
    evaluation: Evaluation
    seed: int = 0
    features: str = ""  # the feature set trained on (for "auto": what it chose on this fold's training recordings)


@dataclass(frozen=True)
class CrossValidation:
    """Leave-one-group-out: one :class:`Fold` per group and training seed; scores averaged over the folds of each
    seed, then mean and standard deviation over the seeds."""

    group_by: str
    features: str
    epochs: int
    seeds: tuple[int, ...]
    folds: tuple[Fold, ...]

    def per_seed(self, method: str) -> FloatArray:
        """(seeds, 1 + len(SEEN)): per seed, the frame accuracy and seen accuracies of ``method`` over the folds."""
        rows = []
        for seed in self.seeds:
            scores = [f.evaluation.method(method) for f in self.folds if f.seed == seed]
            rows.append([np.mean([s.frame_accuracy for s in scores]), *np.mean([s.seen_accuracy for s in scores], 0)])
        return np.array(rows, dtype=np.float64)

    def mean(self, method: str) -> tuple[float, tuple[float, ...]]:
        """(frame accuracy, seen accuracies) of ``method``: the mean over seeds of the mean over folds."""
        m = self.per_seed(method).mean(0)
        return float(m[0]), tuple(float(v) for v in m[1:])

    def std(self, method: str) -> tuple[float, tuple[float, ...]]:
        """The standard deviation over seeds (ddof 0; 0 with one seed) of what :meth:`mean` averages."""
        sd = self.per_seed(method).std(0)
        return float(sd[0]), tuple(float(v) for v in sd[1:])

    def methods(self) -> list[str]:
        return [m.method for m in self.folds[0].evaluation.methods] if self.folds else []

    def to_json(self) -> dict[str, Any]:
        keys = ("frame_accuracy", "seen_accuracy")
        return {
            "group_by": self.group_by,
            "features": self.features,
            "epochs": self.epochs,
            "seeds": list(self.seeds),
            "folds": [
                {
                    "group": f.group,
                    "seed": f.seed,
                    "features": f.features,
                    "train_recordings": f.train,
                    **f.evaluation.to_json(),
                }
                for f in self.folds
            ],  # fmt: skip
            "mean": {m: _no_nan(dict(zip(keys, self.mean(m), strict=True))) for m in self.methods()},
            "std_over_seeds": {m: _no_nan(dict(zip(keys, self.std(m), strict=True))) for m in self.methods()},
        }


def cross_validate_motion(
    paths: Sequence[Path],
    group_by: GroupBy,
    *,
    features: str = "auto",
    seeds: Sequence[int] = (0,),
    policy: GapPolicy | None = None,
    progress: Callable[[str], None] | None = None,
    **train_options: Any,
) -> CrossValidation:
    """Leave one group out: train the LSTM (once per seed) and the baselines on the other groups, score on the
    held-out one.

    The LSTM is trained as ``workmate train motion --recording`` trains it
    (:func:`~workmate.experiments.recognition.train_motion_from_recordings`, with ``train_options``), its
    validation recordings (epoch choice, early stopping) a seeded 20 % of the training groups: people neither in
    training nor in the test (with two groups, one left for training: a seeded 20 % of its recordings).
    ``features="auto"`` is resolved on each fold's training recordings.
    """
    from workmate.experiments.recognition import (
        RECORDING_EPOCHS,
        ValidationSplit,
        recording_features,
        train_motion_from_recordings,
    )
    from workmate.perception.files import load_recording

    seeds = tuple(int(x) for x in seeds)
    if not seeds:
        raise ConfigError("--seeds: at least one training seed")
    groups = group_by.groups(paths)
    names = sorted(set(groups))
    text = group_by.kind + (f":{group_by.pattern}" if group_by.pattern else "")
    if len(names) < 2:
        raise ConfigError(f"--group-by {text}: the recordings form {len(names)} group ({', '.join(names)}); "
                          "leave-one-group-out needs at least 2")  # fmt: skip
    recs = [load_recording(p) for p in paths]
    cache: dict[tuple[str, ...], list[LabelledFrames]] = {}
    folds = []
    for g in names:
        train_idx = [i for i, x in enumerate(groups) if x != g]
        test_idx = [i for i, x in enumerate(groups) if x == g]
        spec, chosen = recording_features([recs[i] for i in train_idx], features)
        if spec.names not in cache:
            cache[spec.names] = [labelled_frames(r, spec, policy) for r in recs]
        frames = cache[spec.names]
        test, train = [frames[i] for i in test_idx], [frames[i] for i in train_idx]
        baselines = _baseline_predictions(train, test)
        for seed in seeds:
            if progress is not None:
                progress(f"{g} (seed {seed})" if len(seeds) > 1 else g)
            model = train_motion_from_recordings(
                [paths[i] for i in train_idx],
                features=features,
                seed=seed,
                split=ValidationSplit("groups" if len(names) > 2 else "fraction", group_by=text, seed=seed),
                **train_options,
            )
            ev = evaluate_frames(model, test, baselines=baselines)
            folds.append(Fold(g, len(train_idx), ev, seed, chosen or features))
    epochs = int(train_options.get("epochs", RECORDING_EPOCHS))
    return CrossValidation(text, features, epochs, seeds, tuple(folds))


def format_evaluation(ev: Evaluation, title: str = "") -> str:
    """A plain-text table: per method, frame accuracy and accuracy at 30 / 50 / 100 % seen; then the model's
    per-class scores and confusion matrix."""
    lines = [title] if title else []
    lines.append(f"{len(ev.recordings)} recordings, {ev.methods[0].frames} labelled frames")
    head = "  ".join(f"{100 * f:>4.0f}% seen" for f in SEEN)
    lines.append(f"{'method':<18} {'frames':>7}  {head}")
    for m in ev.methods:
        cells = "  ".join(f"{a:>9.3f}" for a in m.seen_accuracy)
        lines.append(f"{m.method:<18} {m.frame_accuracy:>7.3f}  {cells}")
    first = ev.methods[0]
    lines.append(f"per class ({first.method}, frames): precision / recall / F0.5 (support)")
    for c in first.classes:
        if c.support or c.precision:
            lines.append(f"  {c.name:<24} {c.precision:.3f} / {c.recall:.3f} / {c.f_half:.3f} ({c.support})")
    lines.append(f"confusion ({first.method}, rows true, columns predicted: {', '.join(ev.classes)})")
    lines.extend("  " + " ".join(f"{v:>5d}" for v in row) for row in first.confusion)
    losses = ev.losses()
    if losses:
        lines.append("the model is " + "; ".join(losses))
    return "\n".join(lines)


def format_cross_validation(cv: CrossValidation) -> str:
    first = cv.seeds[0]
    parts = [format_evaluation(f.evaluation, f"== held out: {f.group} (trained on {f.train} recordings, "
                               f"seed {f.seed}, features {f.features})")
             for f in cv.folds if f.seed == first]  # fmt: skip
    n_groups = len({f.group for f in cv.folds})
    seeds = ", ".join(str(s) for s in cv.seeds)
    parts.append(f"== mean over {n_groups} folds (group by {cv.group_by}, features {cv.features}, up to {cv.epochs} "
                 f"epochs), then mean +- std over {len(cv.seeds)} seed(s) ({seeds})")  # fmt: skip
    head = "  ".join(f"{100 * f:>10.0f}% seen" for f in SEEN)
    parts.append(f"{'method':<18} {'frames':>14}  {head}")
    for m in cv.methods():
        (fa, seen), (sfa, sseen) = cv.mean(m), cv.std(m)
        cells = "  ".join(f"{a:>7.3f}+-{b:.3f}" for a, b in zip(seen, sseen, strict=True))
        parts.append(f"{m:<18} {fa:>7.3f}+-{sfa:.3f}  {cells}")
    lstm, below = cv.mean(MODEL)[1], []
    for m in cv.methods()[1:]:
        for f, a, c in zip(SEEN, lstm, cv.mean(m)[1], strict=True):
            if a < c:
                below.append(f"below {m} at {100 * f:.0f} % seen ({a:.3f} < {c:.3f})")
    if below:
        parts.append("the LSTM is, on the mean, " + "; ".join(below))
    return "\n".join(parts)
