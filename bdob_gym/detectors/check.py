"""`check_detector`: whether a detector keeps the contract of `bdob_gym.detectors.Detector`, for plug-in
authors, in small checks that compose (as Gymnasium's ``check_env`` does for an environment).

    >>> from bdob_gym.detectors import check_detector, make
    >>> report = check_detector(make("my_pkg.det:MyDetector", "keti7"))
    >>> print(report)
    >>> assert report.passed, report

Checks (each on detectors rebuilt as the registry builds them, ``cls(robot, params, stop=..., nominal=...)``,
so that the detector given is left untouched):

- ``interface``: ``name`` and ``Params`` are set, a valid first sample gives a finite signal of
  ``channels`` values, thresholds of the same shape, and no fault;
- ``online_offline``: stepping a recording sample by sample (`Detector.reset`, `Detector.update`) gives
  what `Detector.evaluate` gives on it at once, within 1e-9 (signal, level, alarm, fault), on a clean
  recording and on one with a sensor fault in it, under a stop rule that fires;
- ``fail_safe``: a NaN, an infinite value, a wrong shape, a missing channel or a bad time stamp never
  raises: the output raises the stop signal and says why (``fault``), online and offline, and the
  estimator recovers on the valid samples after it;
- ``reset``: after `Detector.reset`, whatever ran before, the outputs are those of a freshly constructed
  detector (online and offline);
- ``parameters``: every field of ``Params`` refuses a value no parameter takes (NaN; a string for a field
  that is not text) with a ValueError that names the field;
- ``pickle``: a pickled and restored detector, fresh or in the middle of a recording, continues with the
  same outputs (vector environments and worker processes pickle it).

The recording is synthetic: a smooth motion of the robot around its home pose, the nominal inverse
dynamics as measured torque (with a short external torque on the first joint), so that every detector
that follows the nominal model reads a contact and nothing else.
"""

from __future__ import annotations

import dataclasses
import math
import pickle
from collections.abc import Callable

import numpy as np

from bdob_gym.check_report import CheckReport, CheckResult, one_line
from bdob_gym.detectors.base import Detector, DetectorOutput, Recording, StopRule

ONLINE_OFFLINE_TOL = 1e-9
"""Largest online-offline difference of the signal, per unit of its largest magnitude (plus 1)."""
SAMPLES = 600
DT = 1e-3


class CheckFailed(Exception):
    """A check's finding (its message is the report line)."""


def synthetic_recording(det: Detector, seed: int = 0, *, samples: int = SAMPLES, dt: float = DT) -> Recording:
    """A recording for ``det.robot``: each joint moves sinusoidally by up to 0.2 rad about home (within
    its limits), the measured torque is the nominal inverse dynamics minus an external torque of 5 % of
    the first joint's limit from 40 % to 55 % of the recording (M q'' + C q' + G + tau_f = tau + tau_ext)."""
    robot, nominal = det.robot, det.nominal
    rng = np.random.default_rng(seed)
    t = np.arange(samples) * dt
    amplitude = np.minimum(0.2, 0.2 * (robot.q_max - robot.q_min)) * rng.uniform(0.5, 1.0, robot.dof)
    w = 2 * np.pi * rng.uniform(0.5, 1.5, robot.dof)
    phase = w * t[:, None]
    q = np.clip(robot.home + amplitude * np.sin(phase), robot.q_min, robot.q_max)
    dq = amplitude * w * np.cos(phase)
    ddq = -amplitude * w**2 * np.sin(phase)
    tau = np.array([nominal.inverse_dynamics(q[k], dq[k], ddq[k]) for k in range(samples)])
    push = (t >= 0.4 * t[-1]) & (t < 0.55 * t[-1])
    tau[push, 0] -= 0.05 * robot.tau_max[0]
    return Recording(t=t, q=q, dq=dq, tau=tau, tau_cmd=tau.copy())


def _rebuild(det: Detector, stop: StopRule | None = None) -> Detector:
    """A new detector of ``det``'s class, robot, parameters and nominal model, as the registry builds one."""
    return type(det)(det.robot, det.params, stop=stop if stop is not None else det.stop, nominal=det.nominal)


def _online(det: Detector, rec: Recording, start: int = 0, reset: bool = True) -> list[DetectorOutput]:
    outs = []
    for k in range(start, len(rec)):
        if reset and k == start:
            outs.append(det.reset(rec.t[k], rec.q[k], rec.dq[k], rec.tau[k]))
        else:
            cmd = None if rec.tau_cmd is None else rec.tau_cmd[k]
            outs.append(det.update(rec.t[k], rec.q[k], rec.dq[k], rec.tau[k], cmd))
    return outs


def _stack(outs: list[DetectorOutput]) -> dict[str, np.ndarray]:
    return {
        "signal": np.array([np.asarray(o.signal, dtype=float) for o in outs]),
        "level": np.array([int(o.level) for o in outs]),
        "alarm": np.array([bool(o.alarm) for o in outs]),
        "fault": np.array([o.fault or "" for o in outs], dtype=object),
    }


def _offline(det: Detector, rec: Recording) -> dict[str, np.ndarray]:
    res = det.evaluate(rec)
    return {
        "signal": np.asarray(res.signal, dtype=float),
        "level": np.asarray(res.level, dtype=int),
        "alarm": np.asarray(res.alarm, dtype=bool),
        "fault": np.array([f or "" for f in res.fault], dtype=object),
    }


def _difference(a: dict[str, np.ndarray], b: dict[str, np.ndarray], tol: float) -> str | None:
    """Where two output series differ (the first sample and field), or None."""
    sa, sb = a["signal"], b["signal"]
    if sa.shape != sb.shape:
        return f"signal shapes {sa.shape} and {sb.shape}"
    scale = 1.0 + float(np.max(np.abs(np.where(np.isfinite(sa), sa, 0.0)), initial=0.0))
    both_nan = np.isnan(sa) & np.isnan(sb)
    off = ~both_nan & ~(np.abs(sa - sb) <= tol * scale)
    for field in ("level", "alarm", "fault"):
        off |= (a[field] != b[field]).reshape(len(sa), *([1] * (sa.ndim - 1)))
    rows = np.flatnonzero(np.any(off.reshape(len(sa), -1), axis=1))
    if not len(rows):
        return None
    k = int(rows[0])
    for field in ("fault", "alarm", "level"):
        if a[field][k] != b[field][k]:
            return f"sample {k}: {field} {a[field][k]!r} vs {b[field][k]!r}"
    gap = np.abs(sa[k] - sb[k])
    if np.all(np.isnan(gap)):
        return f"sample {k}: the signal is NaN in one only"
    return f"sample {k}: signal differs by {float(np.nanmax(gap)):.3g} (tolerance {tol * scale:.2g})"


def _firing_stop(det: Detector, rec: Recording) -> StopRule:
    """A stop rule under which ``det`` raises alarms on ``rec``: thresholds at half its largest signal,
    contact thresholds at a quarter, debounce 2."""
    signal = np.abs(_rebuild(det, StopRule()).evaluate(rec).signal)
    peak = np.max(np.where(np.isfinite(signal), signal, 0.0), axis=0, initial=0.0)
    peak = np.where(peak > 0, peak, 1.0)
    return StopRule(thresholds=0.5 * peak, contact_thresholds=0.25 * peak, debounce=2)


def _with_fault(rec: Recording, k: int) -> Recording:
    q = rec.q.copy()
    q[k, 0] = np.nan
    return dataclasses.replace(rec, q=q)


# -- the checks ------------------------------------------------------------------------------------------


def _interface(det: Detector, rec: Recording) -> str:
    name = getattr(type(det), "name", None)
    if not isinstance(name, str) or not name:
        raise CheckFailed("the class sets no name (a non-empty string)")
    if not (isinstance(det.Params, type) and isinstance(det.params, det.Params)):
        raise CheckFailed("Params is not a class of which params is an instance")
    try:
        fresh = _rebuild(det)
    except Exception as exc:
        raise CheckFailed(
            "cannot be rebuilt as the registry builds it, cls(robot, params, stop=..., nominal=...): "
            f"{one_line(exc)}"
        ) from exc
    channels = fresh.channels
    if not isinstance(channels, (int, np.integer)) or channels < 1:
        raise CheckFailed(f"channels must be a positive integer, got {channels!r}")
    out = fresh.reset(rec.t[0], rec.q[0], rec.dq[0], rec.tau[0])
    if not isinstance(out, DetectorOutput):
        raise CheckFailed(f"reset returns {type(out).__name__}, not a DetectorOutput")
    if out.fault is not None:
        raise CheckFailed(f"a valid first sample is reported as a fault: {out.fault}")
    signal, threshold = np.asarray(out.signal), np.asarray(out.threshold)
    if signal.shape != (channels,) or not np.all(np.isfinite(signal)):
        raise CheckFailed(f"signal of a valid sample must be {channels} finite values, got {signal!r}")
    if threshold.shape != (channels,):
        raise CheckFailed(f"threshold has shape {threshold.shape}, expected ({channels},)")
    return f"name {name!r}, {channels} channel(s) in {type(det).units}, params {type(det.params).__name__}"


def _online_offline(det: Detector, rec: Recording) -> str:
    stop = _firing_stop(det, rec)
    alarms = 0
    for label, r in (
        ("clean recording", rec),
        ("recording with a NaN sample", _with_fault(rec, len(rec) // 3)),
    ):
        online = _stack(_online(_rebuild(det, stop), r))
        offline = _offline(_rebuild(det, stop), r)
        where = _difference(online, offline, ONLINE_OFFLINE_TOL)
        if where is not None:
            raise CheckFailed(f"{label}: online and offline differ at {where}")
        alarms += int(np.sum(online["alarm"]))
    return f"reset + update equals evaluate on {2 * len(rec)} samples, {alarms} alarms included"


BAD_INPUTS: dict[str, Callable[[Recording, int], tuple]] = {
    "NaN in q": lambda r, k: (
        r.t[k],
        np.where(np.arange(r.q.shape[1]) == 0, np.nan, r.q[k]),
        r.dq[k],
        r.tau[k],
    ),
    "inf in tau": lambda r, k: (
        r.t[k],
        r.q[k],
        r.dq[k],
        np.where(np.arange(r.q.shape[1]) == 0, np.inf, r.tau[k]),
    ),
    "dq of the wrong shape": lambda r, k: (r.t[k], r.q[k], np.append(r.dq[k], 0.0), r.tau[k]),
    "tau missing (None)": lambda r, k: (r.t[k], r.q[k], r.dq[k], None),
    "NaN time stamp": lambda r, k: (math.nan, r.q[k], r.dq[k], r.tau[k]),
}


def _fail_safe(det: Detector, rec: Recording) -> str:
    k = 10
    recover = k + 1 + math.ceil(getattr(_rebuild(det), "warmup_s", 0.0) / DT) + 5
    if recover >= len(rec):
        raise CheckFailed(f"warmup_s = {_rebuild(det).warmup_s!r} s is longer than the recording")
    for what, make in BAD_INPUTS.items():
        fresh = _rebuild(det, StopRule())
        _online(fresh, Recording(rec.t[:k], rec.q[:k], rec.dq[:k], rec.tau[:k], rec.tau_cmd[:k]))
        try:
            out = fresh.update(*make(rec, k))
        except Exception as exc:
            raise CheckFailed(f"{what}: update raised {type(exc).__name__}: {one_line(exc)}") from exc
        if not (isinstance(out, DetectorOutput) and out.alarm and isinstance(out.fault, str) and out.fault):
            got = (
                f"alarm={out.alarm!r}, fault={out.fault!r}" if isinstance(out, DetectorOutput) else repr(out)
            )
            raise CheckFailed(f"{what}: the output must raise the stop signal and name the fault, got {got}")
        outs = _online(fresh, Recording(rec.t, rec.q, rec.dq, rec.tau, rec.tau_cmd), start=k + 1, reset=False)
        last = outs[recover - k - 1]
        if last.fault is not None or not np.all(np.isfinite(np.asarray(last.signal, dtype=float))):
            raise CheckFailed(f"{what}: no recovery on the valid samples after it (fault {last.fault!r})")
    bad = _with_fault(rec, k)
    res = _rebuild(det, StopRule()).evaluate(bad)
    if not (res.alarm[k] and res.fault[k]):
        raise CheckFailed(
            f"evaluate: a NaN sample must raise the stop signal with a fault, got fault {res.fault[k]!r}"
        )
    return f"{len(BAD_INPUTS)} kinds of bad input raise the stop signal with a reason, online and offline"


def _reset(det: Detector, rec: Recording) -> str:
    other = synthetic_recording(det, seed=12345)
    reference = _stack(_online(_rebuild(det), rec))
    used = _rebuild(det)
    _online(used, other)
    used.update(other.t[-1] + 1.0, other.q[-1], other.dq[-1], other.tau[-1])  # a fault left behind
    where = _difference(_stack(_online(used, rec)), reference, 1e-12)
    if where is not None:
        raise CheckFailed(f"after reset the outputs differ from a fresh detector's at {where}")
    where = _difference(_offline(used, rec), _offline(_rebuild(det), rec), 1e-12)
    if where is not None:
        raise CheckFailed(f"evaluate after use differs from a fresh detector's at {where}")
    return "reset (and evaluate) after another recording and a fault give a fresh detector's outputs"


def _parameters(det: Detector, rec: Recording) -> tuple[str, bool]:
    """The detail, and whether any field was checked."""
    params = det.params
    if not dataclasses.is_dataclass(params):
        return f"{type(params).__name__} is not a dataclass: its fields cannot be listed", False
    fields = [f.name for f in dataclasses.fields(params) if f.init]
    if not fields:
        return f"{type(params).__name__} declares no parameters", False
    for field in fields:
        bad_values: list[object] = [math.nan]
        if not isinstance(getattr(params, field), str):
            bad_values.append("not-a-number")
        for bad in bad_values:
            try:
                _rebuild_with(det, dataclasses.replace(params, **{field: bad}))
            except ValueError as exc:
                if field not in str(exc):
                    raise CheckFailed(
                        f"{field}={bad!r}: the ValueError does not name {field!r}: {one_line(exc)}"
                    ) from exc
                continue
            except Exception as exc:
                raise CheckFailed(
                    f"{field}={bad!r} raises {type(exc).__name__}, not ValueError: {one_line(exc)}"
                ) from exc
            raise CheckFailed(f"{field}={bad!r} is accepted")
    return f"{len(fields)} parameters refuse NaN and a string with a ValueError naming them", True


def _rebuild_with(det: Detector, params: object) -> Detector:
    return type(det)(det.robot, params, stop=det.stop, nominal=det.nominal)


def _pickle(det: Detector, rec: Recording) -> str:
    stop = _firing_stop(det, rec)
    try:
        restored = pickle.loads(pickle.dumps(_rebuild(det, stop)))
    except Exception as exc:
        raise CheckFailed(f"pickling a fresh detector fails: {type(exc).__name__}: {one_line(exc)}") from exc
    where = _difference(_stack(_online(restored, rec)), _stack(_online(_rebuild(det, stop), rec)), 1e-12)
    if where is not None:
        raise CheckFailed(f"a restored fresh detector differs at {where}")
    half = len(rec) // 2
    a = _rebuild(det, stop)
    _online(a, Recording(rec.t[:half], rec.q[:half], rec.dq[:half], rec.tau[:half], rec.tau_cmd[:half]))
    try:
        b = pickle.loads(pickle.dumps(a))
    except Exception as exc:
        raise CheckFailed(
            f"pickling a running detector fails: {type(exc).__name__}: {one_line(exc)}"
        ) from exc
    where = _difference(
        _stack(_online(a, rec, start=half, reset=False)),
        _stack(_online(b, rec, start=half, reset=False)),
        1e-12,
    )
    if where is not None:
        raise CheckFailed(f"a detector restored mid-recording continues differently, at {where} after it")
    return "pickled and restored (fresh, and mid-recording) it continues with the same outputs"


CHECKS = ("interface", "online_offline", "fail_safe", "reset", "parameters", "pickle")


def check_detector(det: Detector, recording: Recording | None = None, *, seed: int = 0) -> CheckReport:
    """Check that ``det`` keeps the detector contract (see the module for each check).

    Args:
        det: the detector (left untouched: the checks run on rebuilt copies).
        recording: the samples to run on (default: `synthetic_recording` of ``det.robot``; at least 100
            uniformly sampled rows at 1 ms, longer than the detector's warm-up).
        seed: seed of the synthetic recording.

    Returns the report (one `CheckResult` per name in `CHECKS`); ValueError only for a ``det`` that is not
    a `Detector` or a recording of the wrong robot."""
    if not isinstance(det, Detector):
        raise ValueError(f"det must be a bdob_gym Detector, got {type(det).__name__}")
    rec = synthetic_recording(det, seed) if recording is None else recording
    if not isinstance(rec, Recording) or rec.q.shape[1] != det.robot.dof or len(rec) < 100:
        raise ValueError(f"recording must be a Recording of {det.robot.dof} joints and at least 100 rows")
    subject = f"detector {getattr(det, 'name', '?')!r} ({type(det).__module__}.{type(det).__qualname__})"
    results: list[CheckResult] = []
    for name in CHECKS:
        if name != "interface" and results and results[0].status == "fail":
            results.append(CheckResult(name, "skip", "not run: interface failed"))
            continue
        try:
            if name == "parameters":
                detail, checked = _parameters(det, rec)
                results.append(CheckResult(name, "pass" if checked else "skip", detail))
                continue
            run = {
                "interface": _interface,
                "online_offline": _online_offline,
                "fail_safe": _fail_safe,
                "reset": _reset,
                "pickle": _pickle,
            }[name]
            results.append(CheckResult(name, "pass", run(det, rec)))
        except CheckFailed as exc:
            results.append(CheckResult(name, "fail", str(exc)))
        except Exception as exc:  # whatever breaks a check is its failure, in one line
            results.append(CheckResult(name, "fail", f"{type(exc).__name__}: {one_line(exc)}"))
    return CheckReport(subject=subject, checks=tuple(results))
