"""The policy for bad frames of a skeleton tracker: the stream never crashes its consumer, every repair is counted.

:class:`StreamCleaner` sits between a pose source (a Kinect, the simulator, a file replay) and everything
downstream. Each frame goes through :meth:`StreamCleaner.step`, which returns a :class:`CleanedFrame` or None
(the frame is dropped). It never raises. What happens to each problem, with the counter of :class:`StreamStats`
that records it (``received == accepted + dropped`` always):

=================================  ==================================================  =========================
problem                            what happens                                        counter
=================================  ==================================================  =========================
not a :class:`PoseFrame`           frame dropped                                       ``dropped_malformed``
timestamp NaN or infinite          frame dropped                                       ``dropped_bad_time``
timestamp < last accepted          frame dropped (the stream is never reordered)       ``dropped_out_of_order``
timestamp < last + ``min_dt``      frame dropped (a repeated frame)                    ``dropped_duplicate``
no valid joint in the frame        frame dropped                                       ``dropped_empty``
joint missing or invalid           keeps its last accepted position for up to          ``joints_held`` (per joint
                                   ``hold_s``, marked in ``held``                      and frame)
... for longer than ``hold_s``     stays invalid (NaN) until seen again                ``joints_expired`` (once
                                                                                       per gap)
joint moved too fast               faster than ``max_joint_speed`` since its last      ``jumps_rejected``
                                   accepted position: a tracking jump, invalid for
                                   this frame (so held, as above)
gap > ``stale_after_s``            frame accepted, flagged ``stale``                   ``stale_frames``
required joint expired or absent   frame accepted, flagged ``stale``                   ``stale_frames``
=================================  ==================================================  =========================

Checks run in the order of the table; a dropped frame counts in exactly one ``dropped_*`` counter and changes
no state. A joint is checked against its own last *accepted* position, so a tracker that re-locks after a wrong
position is accepted again once the distance over the elapsed time falls below ``max_joint_speed``. Joints are
matched by name; the cleaned frame carries the joints of the input frame (a joint the frame does not list at all
is not filled in; if it is required, the frame is stale). A consumer with no new frame at time ``t`` asks
:meth:`StreamCleaner.is_stale`.

The online cleaner cannot fill missing frames (it has no future frames). For file replay,
:func:`interpolate_gaps` fills short gaps between frames by linear interpolation, offline.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import asdict, dataclass, fields, replace

import numpy as np

from workmate.errors import ConfigError
from workmate.perception.frame import ARM_JOINTS, BoolArray, FloatArray, PoseFrame, finite_rows


@dataclass(frozen=True)
class GapPolicy:
    """How :class:`StreamCleaner` treats missing joints, tracking jumps and gaps (times in s, speeds in m/s)."""

    #: A missing or invalid joint keeps its last valid position for up to this long (s), marked held.
    hold_s: float = 0.2
    #: Faster than this since its last accepted position (m/s) is a tracking jump. ISO 13855:2010 sets the approach
    #: speed of the hand/arm at 2.0 m/s; fast human reaches peak around 2-3 m/s. Twice the ISO figure leaves room
    #: for fast reaches and tracker noise (Kinect V2 joint jitter of a few cm per frame is ~1 m/s at 30 Hz), while
    #: a tracking jump (tens of cm within one 33 ms frame: ~10 m/s) is well above it. ``inf`` disables the check.
    max_joint_speed: float = 4.0
    #: No accepted frame for longer than this (s), or a required joint invalid beyond the hold: stale.
    stale_after_s: float = 0.2
    #: Joints the consumer needs; any of them invalid beyond the hold makes the frame stale.
    required_joints: tuple[str, ...] = ARM_JOINTS
    #: Frames closer than this (s) to the last accepted one are duplicates.
    min_dt: float = 1e-4

    def __post_init__(self) -> None:
        def number(name: str, lo_open: bool, allow_inf: bool = False) -> None:
            v = getattr(self, name)
            ok = isinstance(v, int | float) and not isinstance(v, bool) and not math.isnan(v)
            ok = ok and (allow_inf or math.isfinite(v)) and (v > 0 if lo_open else v >= 0)
            if not ok:
                bound = "> 0" if lo_open else ">= 0"
                what = "a number " + bound + (" (inf allowed)" if allow_inf else ", finite")
                raise ConfigError(f"GapPolicy.{name} must be {what}, got {v!r}")

        number("hold_s", lo_open=False)
        number("max_joint_speed", lo_open=True, allow_inf=True)
        number("stale_after_s", lo_open=True)
        number("min_dt", lo_open=True)
        req = self.required_joints
        if isinstance(req, str) or not all(isinstance(j, str) and j for j in req):
            raise ConfigError(f"GapPolicy.required_joints must be a tuple of joint names, got {req!r}")
        if len(set(req)) != len(req):
            raise ConfigError(f"GapPolicy.required_joints has duplicates: {tuple(req)}; name each joint once")
        object.__setattr__(self, "required_joints", tuple(req))


@dataclass
class StreamStats:
    """Counters of a :class:`StreamCleaner` (see the module docstring for what each one counts)."""

    received: int = 0
    accepted: int = 0
    dropped_bad_time: int = 0
    dropped_duplicate: int = 0
    dropped_out_of_order: int = 0
    dropped_malformed: int = 0
    dropped_empty: int = 0
    joints_held: int = 0
    joints_expired: int = 0
    jumps_rejected: int = 0
    stale_frames: int = 0

    @property
    def dropped(self) -> int:
        """All dropped frames: ``received - accepted``."""
        return sum(getattr(self, f.name) for f in fields(self) if f.name.startswith("dropped_"))

    def to_dict(self) -> dict[str, int]:
        return asdict(self)

    def summary(self) -> str:
        """One line, e.g. ``received 100, accepted 97, dropped 3 (duplicate 2, empty 1); held 5, ...``."""
        drops = [(f.name[len("dropped_") :], getattr(self, f.name)) for f in fields(self) if f.name[:8] == "dropped_"]
        detail = ", ".join(f"{k.replace('_', ' ')} {v}" for k, v in drops if v)
        return (
            f"received {self.received}, accepted {self.accepted}, dropped {self.dropped}"
            + (f" ({detail})" if detail else "")
            + f"; joints held {self.joints_held}, expired {self.joints_expired}, jumps rejected {self.jumps_rejected}"
            + f"; stale frames {self.stale_frames}"
        )


@dataclass(frozen=True, eq=False)
class CleanedFrame:
    """An accepted frame after repair.

    ``frame`` has held joints filled in (valid) and expired or jumping joints invalid (NaN); ``held[i]`` says
    joint i carries an old position; ``stale`` as in the module docstring; ``gap_s`` is the time (s) since the
    previous accepted frame, 0 for the first one.
    """

    frame: PoseFrame
    held: BoolArray
    stale: bool
    gap_s: float


class StreamCleaner:
    """Online cleaning of a pose stream under a :class:`GapPolicy`. Never raises on a bad frame."""

    def __init__(self, policy: GapPolicy | None = None) -> None:
        self.policy = policy if policy is not None else GapPolicy()
        self.reset()

    def reset(self, keep_stats: bool = False) -> None:
        """Start a new stream: forget all joints and zero the counters (unless ``keep_stats``)."""
        if not keep_stats or not hasattr(self, "_stats"):
            self._stats = StreamStats()
        self._last: dict[str, tuple[FloatArray, float]] = {}  # joint -> (last accepted position (m), its time (s))
        self._expired: set[str] = set()
        self._t_last: float | None = None

    @property
    def stats(self) -> StreamStats:
        """A copy of the counters."""
        return replace(self._stats)

    def step(self, frame: object) -> CleanedFrame | None:
        """Clean one frame; None when it is dropped."""
        s, pol = self._stats, self.policy
        s.received += 1
        if not isinstance(frame, PoseFrame):
            s.dropped_malformed += 1
            return None
        t = _finite_time(frame.t)
        if t is None:
            s.dropped_bad_time += 1
            return None
        if self._t_last is not None and t < self._t_last:
            s.dropped_out_of_order += 1
            return None
        if self._t_last is not None and t - self._t_last < pol.min_dt:
            s.dropped_duplicate += 1
            return None
        if not frame.valid.any():
            s.dropped_empty += 1
            return None
        gap_s = 0.0 if self._t_last is None else t - self._t_last
        self._t_last = t
        xyz = np.full_like(frame.xyz, np.nan)
        held = np.zeros(len(frame.joints), dtype=bool)
        for i, name in enumerate(frame.joints):
            last = self._last.get(name)
            if frame.valid[i]:
                p = frame.xyz[i]
                # a tracking jump: |p - p_last| > v_max * (t - t_last)
                if last is None or float(np.linalg.norm(p - last[0])) <= pol.max_joint_speed * (t - last[1]):
                    xyz[i] = p
                    self._last[name] = (p.copy(), t)
                    self._expired.discard(name)
                    continue
                s.jumps_rejected += 1
            if last is not None and t - last[1] <= pol.hold_s:
                xyz[i], held[i] = last[0], True
                s.joints_held += 1
            elif last is not None and name not in self._expired:
                self._expired.add(name)
                s.joints_expired += 1
        cleaned = PoseFrame(t=t, joints=frame.joints, xyz=xyz, valid=finite_rows(xyz))
        stale = gap_s > pol.stale_after_s or any(cleaned.position(j) is None for j in pol.required_joints)
        s.accepted += 1
        s.stale_frames += int(stale)
        return CleanedFrame(frame=cleaned, held=held, stale=stale, gap_s=gap_s)

    def is_stale(self, t: float) -> bool:
        """Whether a consumer with no new frame at time ``t`` (s) should treat the stream as stale.

        True before the first accepted frame, when more than ``stale_after_s`` has passed since the last accepted
        frame, or when a required joint's last accepted position is older than ``hold_s``.
        """
        tt = _finite_time(t)
        if self._t_last is None or tt is None or tt - self._t_last > self.policy.stale_after_s:
            return True
        for j in self.policy.required_joints:
            last = self._last.get(j)
            if last is None or tt - last[1] > self.policy.hold_s:
                return True
        return False


def interpolate_gaps(
    frames: Iterable[PoseFrame], max_gap_s: float = 0.1, rate_hz: float = 30.0
) -> tuple[list[PoseFrame], int]:
    """Offline: fill missing frames inside short gaps by linear interpolation (file replay only).

    Between consecutive frames ``a``, ``b`` with ``0 < b.t - a.t <= max_gap_s`` (s), the ``round((b.t - a.t) *
    rate_hz) - 1`` missing frames are inserted, evenly spaced in time. A joint of ``a`` is interpolated where it
    is valid in both frames and is invalid in the inserted frames otherwise. Longer gaps, non-finite, duplicate
    or out-of-order timestamps are left alone (the stream cleaner deals with those). Returns the frames and the
    number inserted.
    """
    for name, v in (("max_gap_s", max_gap_s), ("rate_hz", rate_hz)):
        if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
            raise ConfigError(f"interpolate_gaps: {name} must be a finite number > 0, got {v!r}")
    frames = list(frames)
    out: list[PoseFrame] = []
    n_filled = 0
    for a, b in zip(frames, frames[1:], strict=False):
        out.append(a)
        dt = float(b.t) - float(a.t)
        n = round(dt * rate_hz) - 1 if math.isfinite(dt) else 0
        if not (0 < dt <= max_gap_s + 1e-9 and n >= 1):
            continue
        pb = [b.position(j) for j in a.joints]
        xyz_b = np.array([p if p is not None else np.full(3, np.nan) for p in pb])
        valid = a.valid & finite_rows(xyz_b)
        for k in range(1, n + 1):
            s = k / (n + 1)
            # p(t_a + s dt) = (1 - s) p_a + s p_b
            xyz = np.where(valid[:, None], (1 - s) * a.xyz + s * xyz_b, np.nan)
            out.append(PoseFrame(t=float(a.t) + s * dt, joints=a.joints, xyz=xyz, valid=valid))
        n_filled += n
    out.extend(frames[-1:])
    return out, n_filled


def _finite_time(t: float) -> float | None:
    try:
        v = float(t)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None
