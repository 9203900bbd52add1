"""Sensor-fault monitor: plausibility checks on the joint signals, shared by every detector.

A collision detector reads a dropout, a stuck channel, a spike or a drift as a torque it cannot explain,
i.e. as a collision. Real arms report such faults separately (libfranka's ``tau_j_range_violation`` and
``communication_constraints_violation`` beside ``joint_reflex``). `FaultMonitor` does that on the signals a
detector sees (t, q, q', tau, optionally tau_cmd), one sample at a time (`FaultMonitor.update`) or over a
recording (`FaultMonitor.evaluate`, the same compiled scan: equal to online bit for bit). A detector built
with ``monitor=`` (`bdob_gym.detectors.make`) treats a flagged sample as an input fault: alarm raised,
reason reported, estimator restarted with its warm-up.

The checks, each designed against what `bdob_gym.simulation.sensors` injects (the reason starts with
the kind):

======================  =====================================================================================
reason                  test (sample k; "ref": the last sample the monitor did not flag; p: `Params`)
======================  =====================================================================================
``dropout`` (moving)    q, q' and tau of every joint bit-identical to the sample before while the repeated q'
                        says a joint moved more than ``motion_rad`` since q last changed (a lost bus frame
                        repeated under a fresh stamp: the injected dropout repeats every channel)
``dropout`` (at rest)   the same repeat for ``stuck_samples`` samples (sensor noise changes them sooner)
``stuck`` tau[i]        tau_i bit-identical for ``stuck_samples`` samples, or for two while tau_cmd_i moved
                        more than ``tau_jump_nm`` (the injected stuck fault freezes one channel)
``stuck`` q[i]          q_i bit-identical while the integral of q'_i since says it moved > ``motion_rad``
``stuck`` q'[i]         q'_i bit-identical while q_i moved more than ``motion_rad`` away from what that
                        velocity gives (a stuck q' shows as soon as the joint accelerates)
``spike`` q[i]          |q_k - q_ref - sum of q'_j (t_j - t_j-1) since ref| / (t_k - t_ref) > ``q_dq_rad_s``
``spike`` q'[i]         |q'_k - q'_ref| > ``dq_jump_rad_s`` while the position's mean velocity since ref moved
                        less than ``dq_seen`` of that jump (a velocity the position does not show)
``spike`` tau[i]        with tau_cmd: |(tau - tau_cmd)_k - (tau - tau_cmd)_ref| > ``tau_jump_nm`` +
                        ``gain_tol`` |tau_cmd_k - tau_cmd_ref|; without: |tau_k - tau_ref| > ``tau_step_nm``
                        + ``tau_rate_nm_s`` (t_k - t_ref)
``drift`` tau[i]        with tau_cmd: the fast minus the slow exponential mean (``drift_fast_s``,
                        ``drift_slow_s``) of tau - tau_cmd beyond ``drift_nm`` + ``gain_tol`` times that of
                        tau_cmd (the slow mean is then reset to the fast one: one flag per step of offset)
======================  =====================================================================================

A spike test that fails against ref but passes against the sample before, right after the same test
flagged that sample, is a level that stays (a step, not a one-sample outlier): accepted. A time stamp that
does not increase, or a gap above ``gap_s``, restarts the monitor (no history, nothing flagged). NaN and
implausible values are the base class's faults (`bdob_gym.detectors.base.validate`); a standalone monitor
reports them as ``nan`` without using the sample.

What passes (measured on the `faulty` preset, tests/test_fault_monitor.py): a drift below ``drift_nm``
passes as a change of the torque-sensor offset (the preset's drifts reach 0.025-0.25 N m; a band-pass
detector's high-pass removes such a step in about 1 / U); q and q' drifts (at most 2.5e-3 rad and
2.5e-3 rad/s) pass as encoder and velocity offsets; a q' spike whose position shows it (an impact in the
first nine tenths of a control step looks alike) and a stuck channel shorter than its test are not flagged.
An impact in the last tenth of a step, or a torque step beyond ``tau_step_nm`` on a log without tau_cmd,
is flagged: the arm stops either way (fail-safe), reported as a sensor fault.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from numba import njit

from bdob_gym.detectors import checks
from bdob_gym.truth import Recording

KINDS = ("dropout", "stuck", "spike", "drift", "nan")
"""The first word of every reason the monitor gives (then ``:``)."""

# Reason codes of the compiled scan (0: nothing flagged).
DROPOUT_MOVING, DROPOUT_REST, STUCK_TAU, STUCK_TAU_CMD, STUCK_Q, STUCK_DQ = 1, 2, 3, 4, 5, 6
SPIKE_Q, SPIKE_DQ, SPIKE_TAU_CMD, SPIKE_TAU, DRIFT = 7, 8, 9, 10, 11


@dataclass(frozen=True)
class FaultMonitorParams:
    """The monitor's limits (defaults for the `realistic` sensor preset at a 1 kHz control rate).

    Attributes:
        stuck_samples: samples a torque channel (or every channel at once: a dropout at rest) may stay
            bit-identical. The realistic preset's 0.05 N m noise on a 0.01 N m step gives m equal samples
            by chance with probability at most 4.1e-11 for m = 10 (`chance_run`), 1.0e-3 per hour over 7
            joints at 1 kHz (m = 9: 0.014 per hour, m = 8: 0.18). The longest run measured on clean
            episodes of 7 arms is 4 samples (6 with `motor_encoder`, 9 with `franka_measured`, whose
            0.025 N m noise on a 0.025 N m step needs 23: `for_sensors`).
        motion_rad: how far (rad) q' must say a joint moved for an unchanged q to be a fault: twice a
            16-bit encoder's step (9.6e-5 rad), 33 steps of the realistic 20-bit one; the drive's velocity
            noise integrates to 2.4e-5 rad over the longest clean standstill measured (146 samples).
        q_dq_rad_s: largest mean velocity (rad/s) by which q and the integral of q' may disagree over a
            step: four times the Panda's joint speed limits (2.2-2.6 rad/s, libfranka), twice FR3's
            fastest joint (5.26 rad/s); measured on the clean episodes (7 arms, realistic, differenced and
            motor_encoder sensors, joint speeds below 3 rad/s): 0.26 rad/s in free motion, 0.30 rad/s with
            contacts. A q spike of the faulty preset (0.05 rad in 1 ms) is 50 rad/s.
        dq_jump_rad_s: a q' change (rad/s) that sensor noise does not make: 10 standard deviations of the
            realistic drive's velocity-noise difference (0.002 sqrt(2) rad/s); free motion changes q' by
            at most 0.016 rad/s per step in the clean episodes.
        dq_seen: share of a q' jump that the position's mean velocity over the same step must show for
            the jump to be real motion: 0.1. Measured on 1,236 s of clean realistic episodes of 7 arms
            (113 collisions): no flag in the 900 s of collision-free motion, 2 during contacts (an impact
            late in a step), 12 after contacts while the open-loop arm flailed at 4-68 rad/s; against 33
            of the faulty preset's 39 q' spikes.
        tau_jump_nm: largest step (N m) of tau - tau_cmd from one sample to the next: three times Franka's
            torque-rate limit per 1 ms step (1000 N m/s, libfranka ``kMaxTorqueRate``) and 40 standard
            deviations of the realistic noise difference; measured on clean episodes: 0.4 N m in free
            motion, 3.5 N m at impacts where tau_cmd jumped 355 N m (covered by ``gain_tol``).
        gain_tol: torque-sensor gain error allowed against the command, twice the realistic preset's 1 %.
        tau_step_nm: largest step (N m) of tau itself in one sample when tau_cmd is not given, plus
            ``tau_rate_nm_s`` per second: above the simulated controller's steps in collision-free motion
            (10.3 N m, iiwa) and the franka-touch logs' 3.6 N m per 5 ms; below the faulty preset's 20 N m
            spike at 1 kHz. Without tau_cmd an impact's controller step (up to 355 N m) exceeds it.
        tau_rate_nm_s: torque rate (N m/s) allowed on top of ``tau_step_nm``: libfranka's ``kMaxTorqueRate``.
        drift_nm: change (N m) of tau - tau_cmd between its fast and slow mean that is a drift: about
            9 standard deviations of that difference under the realistic noise where the command is
            steady (measured on 840 s of clean collision-free motion of 7 arms: 0.0069 N m, largest
            0.034 N m; with ``gain_tol`` the statistic never came above 0.57 of its bound).
        drift_fast_s, drift_slow_s: time constants (s) of the two means (each starts as a plain mean):
            the fast one averages 20 samples of noise, the slow one is ten times slower (a steady offset
            and the gain error on a slowly changing command cancel). A ramp of 5 N m/s (the faulty
            preset's) is flagged about 30 ms after its start (median): ramps shorter than that are flagged
            after they end, by the offset they leave, or not at all (below 0.06 N m).
        gap_s: a time step (s) above which the monitor restarts (no history across a gap): ten times the
            detectors' ``dt_max``.
    """

    stuck_samples: int = 10
    motion_rad: float = 2e-4
    q_dq_rad_s: float = 10.0
    dq_jump_rad_s: float = 0.03
    dq_seen: float = 0.1
    tau_jump_nm: float = 3.0
    gain_tol: float = 0.02
    tau_step_nm: float = 12.0
    tau_rate_nm_s: float = 1000.0
    drift_nm: float = 0.06
    drift_fast_s: float = 0.02
    drift_slow_s: float = 0.2
    gap_s: float = 0.05

    def __post_init__(self) -> None:
        value = self.stuck_samples
        if not isinstance(value, (int, np.integer)) or isinstance(value, (bool, np.bool_)) or value < 2:
            raise ValueError(f"stuck_samples must be an integer >= 2, got {value!r}")
        object.__setattr__(self, "stuck_samples", int(value))
        for f in fields(self)[1:]:
            object.__setattr__(self, f.name, checks.number(f.name, getattr(self, f.name)))
        if self.dq_seen >= 1:
            raise ValueError(f"dq_seen must lie in (0, 1), got {self.dq_seen!r}")
        if self.drift_fast_s >= self.drift_slow_s:
            raise ValueError(
                f"drift_fast_s must be below drift_slow_s ({self.drift_slow_s!r}), got {self.drift_fast_s!r}"
            )

    @classmethod
    def for_sensors(
        cls, sensors: Any, dof: int = 7, rate_hz: float = 1000.0, per_hour: float = 1e-2, **changes: Any
    ) -> FaultMonitorParams:
        """The defaults with ``stuck_samples`` for torque sensors of known noise and step (a
        `bdob_gym.simulation.sensors.SensorSpec` or a preset name): the smallest run length that ``dof`` noisy
        channels at ``rate_hz`` show by chance less than ``per_hour`` times an hour (`chance_run`).
        ``changes``: other fields. A sensor without noise repeats at rest: run lengths of 10 s."""
        from bdob_gym.simulation import sensors as sensors_mod

        spec = sensors_mod.resolve(sensors)
        rate = checks.number("rate_hz", rate_hz)
        budget = checks.number("per_hour", per_hour) / (3600.0 * rate * checks.number("dof", dof))
        sigma, step = spec.torque_noise_nm, spec.torque_resolution_nm
        m = round(10 * rate)
        if sigma > 0:
            m = 2
            while chance_run(sigma, step, m) > budget and m < 10 * rate:
                m += 1
        return cls(**{"stuck_samples": m, **changes})


def chance_run(sigma: float, step: float, m: int) -> float:
    """Probability that ``m`` consecutive samples of a constant plus white noise N(0, sigma^2), quantised
    to ``step`` (0: none), are equal: sum over steps b of P_b^m, at the worst position of the constant
    within a step (0 without quantisation: a continuous value never repeats)."""
    if step <= 0:
        return 0.0
    worst = 0.0
    edges = (np.arange(-(int(12 * sigma / step) + 2), int(12 * sigma / step) + 3) - 0.5) * step
    for mu in np.linspace(0.0, step, 11):
        cdf = 0.5 * (1.0 + np.array([math.erf((e - mu) / (sigma * math.sqrt(2.0))) for e in edges]))
        worst = max(worst, float(np.sum(np.diff(cdf) ** m)))
    return worst


# Limits (`FaultMonitorParams` in field order) as the compiled checks read them.
(
    L_STUCK,
    L_MOTION,
    L_Q_DQ,
    L_DQ_JUMP,
    L_DQ_SEEN,
    L_TAU_JUMP,
    L_GAIN,
    L_TAU_STEP,
    L_TAU_RATE,
    L_DRIFT,
    L_FAST,
    L_SLOW,
    L_GAP,
) = range(13)

# The state carried from sample to sample: rows of ``X`` (n joints each), of ``R`` and entries of ``K``.
# prev: q, q', tau, tau_cmd of the last sample seen; ref: the same of the last sample not flagged; start:
# q and t where each q' run began, tau_cmd where each tau run began; moved: integral of q' since q last
# changed; since: integral of q' since ref; means: fast and slow of tau - tau_cmd, then of tau_cmd.
PREV_Q, PREV_DQ, PREV_TAU, PREV_CMD, REF_Q, REF_DQ, REF_TAU, REF_CMD = range(8)
START_Q, START_T, START_CMD, MOVED, SINCE, E_FAST, E_SLOW, C_FAST, C_SLOW = range(8, 17)
RUN_Q, RUN_DQ, RUN_TAU = range(3)  # rows of ``R``: repeats of each channel
# ``K``: t of prev and of ref, whether prev and ref had tau_cmd, t of the last mean update (NaN: none),
# samples in the means, repeats of the whole sample, the previous sample's code.
T_PREV, T_REF, PREV_HAS, REF_HAS, T_MEAN, MEANS, FULL, LAST = range(8)


def _new_state(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    K = np.full(8, np.nan)
    return np.zeros((17, n)), np.zeros((3, n), dtype=np.int64), K


@njit(cache=True)
def _begin(tk, q, dq, tau, cmd, c_ok, X, R, K):  # pragma: no cover - compiled
    """Start the history at this sample: it becomes prev and ref; runs, integrals and means restart."""
    for i in range(q.shape[0]):
        c = cmd[i] if c_ok else np.nan
        X[PREV_Q, i] = X[REF_Q, i] = X[START_Q, i] = q[i]
        X[PREV_DQ, i] = X[REF_DQ, i] = dq[i]
        X[PREV_TAU, i] = X[REF_TAU, i] = tau[i]
        X[PREV_CMD, i] = X[REF_CMD, i] = X[START_CMD, i] = c
        X[START_T, i] = tk
        X[MOVED, i] = X[SINCE, i] = 0.0
        X[E_FAST, i] = X[E_SLOW, i] = tau[i] - c
        X[C_FAST, i] = X[C_SLOW, i] = c
        R[RUN_Q, i] = R[RUN_DQ, i] = R[RUN_TAU, i] = 0
    K[T_PREV] = K[T_REF] = tk
    K[PREV_HAS] = K[REF_HAS] = 1.0 if c_ok else 0.0
    K[T_MEAN] = tk if c_ok else np.nan
    K[MEANS] = 1.0
    K[FULL] = K[LAST] = 0.0


@njit(cache=True)
def _q_off(qk, q0, integral, span, L):  # pragma: no cover - compiled
    """The q-q' disagreement (rad/s) over ``span`` seconds, if beyond ``q_dq_rad_s``; else 0."""
    u = (qk - q0 - integral) / span
    return u if abs(u) > L[L_Q_DQ] else 0.0


@njit(cache=True)
def _dq_off(dqk, qk, dq0, q0, span, L):  # pragma: no cover - compiled
    """The q' jump (rad/s) against (q0, dq0) ``span`` seconds before, if the position does not show it."""
    a = dqk - dq0
    if abs(a) <= L[L_DQ_JUMP]:
        return 0.0
    return a if abs((qk - q0) / span - dq0) < L[L_DQ_SEEN] * abs(a) else 0.0


@njit(cache=True)
def _tau_off(tk, ck, c_ok, t0, c0, c0_ok, span, L):  # pragma: no cover - compiled
    """(jump, bound, code) of tau against an earlier sample: against tau_cmd when both have it."""
    if c_ok and c0_ok:
        return (tk - ck) - (t0 - c0), L[L_TAU_JUMP] + L[L_GAIN] * abs(ck - c0), SPIKE_TAU_CMD
    return tk - t0, L[L_TAU_STEP] + L[L_TAU_RATE] * span, SPIKE_TAU


@njit(cache=True)
def _check(tk, q, dq, tau, cmd, c_ok, L, X, R, K):  # pragma: no cover - compiled
    """Check one sample (vectors of n joints) and carry the state on: (code, joint, value, bound, run)
    with code 0 when nothing is flagged, joint -1 for all, the value and the bound the test compared and
    the samples of the run."""
    n = q.shape[0]
    t_prev = K[T_PREV]
    if not (tk > t_prev) or tk - t_prev > L[L_GAP]:  # also NaN: no history yet
        _begin(tk, q, dq, tau, cmd, c_ok, X, R, K)
        return 0, -1, 0.0, 0.0, 0
    dt = tk - t_prev
    full = True
    for i in range(n):
        inc = dt * dq[i]
        X[SINCE, i] += inc
        if q[i] == X[PREV_Q, i]:
            R[RUN_Q, i] += 1
            X[MOVED, i] += inc
        else:
            full = False
            R[RUN_Q, i] = 0
            X[MOVED, i] = 0.0
        if dq[i] == X[PREV_DQ, i]:
            R[RUN_DQ, i] += 1
        else:
            full = False
            R[RUN_DQ, i] = 0
            X[START_Q, i] = q[i]
            X[START_T, i] = tk
        if tau[i] == X[PREV_TAU, i]:
            R[RUN_TAU, i] += 1
        else:
            full = False
            R[RUN_TAU, i] = 0
            X[START_CMD, i] = cmd[i] if c_ok else np.nan
    K[FULL] = K[FULL] + 1.0 if full else 0.0
    c, j, v, b, m = 0, -1, 0.0, 0.0, 0
    # dropout: the whole sample repeats
    if K[FULL] > 0:
        jm = 0
        for i in range(n):
            if abs(X[MOVED, i]) > abs(X[MOVED, jm]):
                jm = i
        if abs(X[MOVED, jm]) > L[L_MOTION]:
            c, j, v, b, m = DROPOUT_MOVING, jm, X[MOVED, jm], L[L_MOTION], int(K[FULL]) + 1
        elif K[FULL] + 1 >= L[L_STUCK]:
            c, m = DROPOUT_REST, int(K[FULL]) + 1
    # stuck: one channel repeats
    for i in range(n):
        if c != 0:
            break
        r = R[RUN_TAU, i]
        if r + 1 >= L[L_STUCK]:
            c, j, v, m = STUCK_TAU, i, tau[i], r + 1
        elif r > 0 and c_ok and abs(cmd[i] - X[START_CMD, i]) > L[L_TAU_JUMP]:
            c, j, v, b, m = STUCK_TAU_CMD, i, cmd[i] - X[START_CMD, i], L[L_TAU_JUMP], r + 1
    for i in range(n):
        if c != 0:
            break
        if R[RUN_Q, i] > 0 and abs(X[MOVED, i]) > L[L_MOTION]:
            c, j, v, b, m = STUCK_Q, i, X[MOVED, i], L[L_MOTION], R[RUN_Q, i] + 1
    for i in range(n):
        if c != 0:
            break
        if R[RUN_DQ, i] > 0:
            off = q[i] - X[START_Q, i] - dq[i] * (tk - X[START_T, i])
            if abs(off) > L[L_MOTION]:
                c, j, v, b, m = STUCK_DQ, i, off, L[L_MOTION], R[RUN_DQ, i] + 1
    # spikes: against the last sample not flagged; a level that stays is accepted the sample after
    span = tk - K[T_REF]
    ref_cmd = K[REF_HAS] > 0.0
    prev_cmd = K[PREV_HAS] > 0.0
    again = int(K[LAST])
    if c == 0:
        for i in range(n):
            u = _q_off(q[i], X[REF_Q, i], X[SINCE, i], span, L)
            if u != 0.0:
                c, j, v, b = SPIKE_Q, i, u, L[L_Q_DQ]
                break
        if c == SPIKE_Q and again == SPIKE_Q:
            c = 0
            for i in range(n):
                inc = dt * dq[i]
                if _q_off(q[i], X[PREV_Q, i], inc, dt, L) != 0.0:
                    c = SPIKE_Q
    if c == 0:
        for i in range(n):
            a = _dq_off(dq[i], q[i], X[REF_DQ, i], X[REF_Q, i], span, L)
            if a != 0.0:
                c, j, v, b = SPIKE_DQ, i, a, L[L_DQ_JUMP]
                break
        if c == SPIKE_DQ and again == SPIKE_DQ:
            c = 0
            for i in range(n):
                if _dq_off(dq[i], q[i], X[PREV_DQ, i], X[PREV_Q, i], dt, L) != 0.0:
                    c = SPIKE_DQ
    if c == 0:
        for i in range(n):
            d, bound_i, kind = _tau_off(tau[i], cmd[i], c_ok, X[REF_TAU, i], X[REF_CMD, i], ref_cmd, span, L)
            if abs(d) > bound_i:
                c, j, v, b = kind, i, d, bound_i
                break
        if (c == SPIKE_TAU or c == SPIKE_TAU_CMD) and (again == SPIKE_TAU or again == SPIKE_TAU_CMD):
            c = 0
            for i in range(n):
                d, bound_i, kind = _tau_off(
                    tau[i], cmd[i], c_ok, X[PREV_TAU, i], X[PREV_CMD, i], prev_cmd, dt, L
                )
                if abs(d) > bound_i:
                    c = kind
    # drift: tau - tau_cmd leaves its slow mean (the means take samples not flagged only)
    if c == 0 and c_ok:
        if not (K[T_MEAN] == K[T_MEAN]):
            K[MEANS] = 1.0
            for i in range(n):
                X[E_FAST, i] = X[E_SLOW, i] = tau[i] - cmd[i]
                X[C_FAST, i] = X[C_SLOW, i] = cmd[i]
        else:
            # exponential means that start as plain means (no bias from the first sample)
            K[MEANS] += 1.0
            h = min(tk - K[T_MEAN], dt)  # samples flagged in between are missing, not time passed
            af = max(1.0 - math.exp(-h / L[L_FAST]), 1.0 / K[MEANS])
            asl = max(1.0 - math.exp(-h / L[L_SLOW]), 1.0 / K[MEANS])
            for i in range(n):
                e = tau[i] - cmd[i]
                X[E_FAST, i] += af * (e - X[E_FAST, i])
                X[E_SLOW, i] += asl * (e - X[E_SLOW, i])
                X[C_FAST, i] += af * (cmd[i] - X[C_FAST, i])
                X[C_SLOW, i] += asl * (cmd[i] - X[C_SLOW, i])
            for i in range(n):
                d = X[E_FAST, i] - X[E_SLOW, i]
                bound_i = L[L_DRIFT] + L[L_GAIN] * abs(X[C_FAST, i] - X[C_SLOW, i])
                if abs(d) > bound_i:
                    c, j, v, b = DRIFT, i, d, bound_i
                    break
            if c == DRIFT:  # the new offset becomes the normal: one flag per step of offset
                for i in range(n):
                    X[E_SLOW, i] = X[E_FAST, i]
                    X[C_SLOW, i] = X[C_FAST, i]
        K[T_MEAN] = tk
    for i in range(n):
        X[PREV_Q, i] = q[i]
        X[PREV_DQ, i] = dq[i]
        X[PREV_TAU, i] = tau[i]
        X[PREV_CMD, i] = cmd[i] if c_ok else np.nan
    K[T_PREV] = tk
    K[PREV_HAS] = 1.0 if c_ok else 0.0
    K[LAST] = c
    if c == 0:
        for i in range(n):
            X[REF_Q, i] = q[i]
            X[REF_DQ, i] = dq[i]
            X[REF_TAU, i] = tau[i]
            X[REF_CMD, i] = X[PREV_CMD, i]
            X[SINCE, i] = 0.0
        K[T_REF] = tk
        K[REF_HAS] = K[PREV_HAS]
    return c, j, v, b, m


@njit(cache=True)
def _scan(t, q, dq, tau, cmd, has_cmd, L, X, R, K, out):  # pragma: no cover - compiled
    """`_check` on rows 0..T-1 in order; ``out`` (T, 5): code, joint, value, bound, run per row."""
    for k in range(len(t)):
        c, j, v, b, m = _check(t[k], q[k], dq[k], tau[k], cmd[k], has_cmd[k], L, X, R, K)
        out[k, 0] = c
        out[k, 1] = j
        out[k, 2] = v
        out[k, 3] = b
        out[k, 4] = m


def reason(code: int, joint: int, value: float, bound: float, count: int) -> str:
    """The reason text of one flagged sample (its kind, then what the test saw)."""
    j = joint
    if code == DROPOUT_MOVING:
        return (
            f"dropout: q, q' and tau repeat for {count} samples while q'[{j}] says the joint moved "
            f"{value:.2g} rad (> {bound:g})"
        )
    if code == DROPOUT_REST:
        return f"dropout: q, q' and tau repeat for {count} samples (the sensor noise changes them sooner)"
    if code == STUCK_TAU:
        return f"stuck: tau[{j}] = {value:.6g} N m for {count} samples (its noise changes it sooner)"
    if code == STUCK_TAU_CMD:
        return f"stuck: tau[{j}] unchanged for {count} samples while tau_cmd[{j}] moved {value:.3g} N m"
    if code == STUCK_Q:
        return f"stuck: q[{j}] unchanged for {count} samples while q'[{j}] says it moved {value:.2g} rad"
    if code == STUCK_DQ:
        return (
            f"stuck: q'[{j}] unchanged for {count} samples while q[{j}] moved {value:.2g} rad away from "
            "that velocity"
        )
    if code == SPIKE_Q:
        return f"spike: q[{j}] and the integral of q'[{j}] disagree by {value:.3g} rad/s (> {bound:g})"
    if code == SPIKE_DQ:
        return f"spike: q'[{j}] jumped {value:.3g} rad/s and q[{j}] did not follow"
    if code == SPIKE_TAU_CMD:
        return f"spike: tau[{j}] jumped {value:.3g} N m against tau_cmd[{j}] (> {bound:.3g} N m)"
    if code == SPIKE_TAU:
        return f"spike: tau[{j}] jumped {value:.3g} N m (> {bound:.3g} N m; no tau_cmd)"
    if code == DRIFT:
        return f"drift: tau[{j}] - tau_cmd[{j}] moved {value:.3g} N m from its slow mean (> {bound:.3g} N m)"
    raise ValueError(f"unknown monitor code {code!r}")


class FaultMonitor:
    """Online and offline sensor-fault checks (see the module docstring for every test and its limit).

    Args:
        params: a `FaultMonitorParams` (None: the defaults).

    ``update(t, q, dq, tau, tau_cmd=None)`` checks one sample (one value per joint) and returns the
    reason or None; ``evaluate(recording)`` returns the reason of every row ("" where fine), equal to
    `reset` and then `update` on every row with that row's tau_cmd; ``reset()`` forgets the history. The
    first sample, and the first after a restart (`FaultMonitorParams.gap_s`), is never flagged. A sample
    with a value that is not finite is reported (``nan: ...``) and not used.
    """

    Params = FaultMonitorParams

    def __init__(self, params: FaultMonitorParams | None = None) -> None:
        params = FaultMonitorParams() if params is None else params
        if not isinstance(params, FaultMonitorParams):
            raise ValueError(f"params must be a FaultMonitorParams, got {type(params).__name__}")
        self.params = params
        self._limits = np.array([float(getattr(params, f.name)) for f in fields(params)])
        self._state: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def reset(self) -> None:
        """Forget the history: the next sample starts it."""
        self._state = None

    def update(self, t: float, q, dq, tau, tau_cmd=None) -> str | None:
        """The fault reason of this sample, or None."""
        rows = [np.asarray(v, dtype=float).reshape(-1) for v in (q, dq, tau)]
        n = len(rows[0])
        cmd = None if tau_cmd is None else np.asarray(tau_cmd, dtype=float).reshape(-1)
        for name, row in zip(("dq", "tau", "tau_cmd"), (*rows[1:], cmd), strict=True):
            if row is not None and row.shape != (n,):
                raise ValueError(f"{name} has {row.size} values, q has {n}")
        bad = _not_finite(float(t), *rows, cmd)
        return bad if bad is not None else self.check(float(t), *rows, cmd)

    def check(self, t: float, q: np.ndarray, dq: np.ndarray, tau: np.ndarray, tau_cmd) -> str | None:
        """`update` for a sample already validated: finite float vectors of one length (a detector's)."""
        X, R, K = self._ready(len(q))
        has = tau_cmd is not None
        code, joint, value, bound, run = _check(
            t, q, dq, tau, tau_cmd if has else q, has, self._limits, X, R, K
        )
        return None if code == 0 else reason(code, joint, value, bound, run)

    def evaluate(self, rec: Recording) -> np.ndarray:
        """Reasons per row of ``rec`` (object array, "" where fine), from a fresh history; the monitor is
        left as after its last row."""
        return self.scan(rec, np.full(len(rec), rec.tau_cmd is not None))

    def scan(self, rec: Recording, has_cmd: np.ndarray) -> np.ndarray:
        """`evaluate`, with which rows carry their tau_cmd (a detector's first row, from ``reset``, has
        none)."""
        self.reset()
        T, n = rec.q.shape
        has_cmd = np.asarray(has_cmd, dtype=bool)
        cmd = np.zeros((T, n)) if rec.tau_cmd is None else rec.tau_cmd
        finite = np.isfinite(rec.t) & np.all(
            np.isfinite(rec.q) & np.isfinite(rec.dq) & np.isfinite(rec.tau), 1
        )
        finite &= ~has_cmd | np.all(np.isfinite(cmd), axis=1)
        out = np.full(T, "", dtype=object)
        for k in np.flatnonzero(~finite):
            out[k] = _not_finite(rec.t[k], rec.q[k], rec.dq[k], rec.tau[k], cmd[k] if has_cmd[k] else None)
        rows = np.flatnonzero(finite)
        arrays = [rec.t, rec.q, rec.dq, rec.tau, cmd]
        if len(rows) < T:
            arrays, has_cmd = [a[rows] for a in arrays], has_cmd[rows]
        flags = np.zeros((len(rows), 5))
        _scan(
            *(np.ascontiguousarray(a, dtype=float) for a in arrays),
            has_cmd,
            self._limits,
            *self._ready(n),
            flags,
        )
        for p in np.flatnonzero(flags[:, 0]):
            code, joint, value, bound, run = flags[p]
            out[rows[p]] = reason(int(code), int(joint), value, bound, int(run))
        return out

    def _ready(self, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if self._state is None or self._state[0].shape[1] != n:
            self._state = _new_state(n)
        return self._state

    def __repr__(self) -> str:
        return f"FaultMonitor({self.params!r})"


def _not_finite(t: float, q, dq, tau, tau_cmd) -> str | None:
    """The ``nan`` reason of a sample with a value that is not finite, or None."""
    if not math.isfinite(t):
        return f"nan: time stamp t is not finite ({t!r})"
    for name, row in (("q", q), ("dq", dq), ("tau", tau), ("tau_cmd", tau_cmd)):
        if row is None:
            continue
        bad = np.flatnonzero(~np.isfinite(row))
        if len(bad):
            return f"nan: {name}[{bad[0]}] is not finite ({row[bad[0]]})"
    return None


def resolve(monitor: FaultMonitor | bool | None) -> FaultMonitor | None:
    """The monitor a detector keeps for the ``monitor`` argument: None or False (none), True (the
    defaults), or a fresh monitor with the parameters of the `FaultMonitor` given (never shared: each
    detector carries its own history)."""
    if monitor is None or monitor is False:
        return None
    if monitor is True:
        return FaultMonitor()
    if isinstance(monitor, FaultMonitor):
        return FaultMonitor(monitor.params)
    raise ValueError(f"monitor must be a FaultMonitor, True, False or None, got {monitor!r}")
