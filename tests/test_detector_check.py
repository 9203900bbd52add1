"""check_detector: every built-in detector keeps the contract, and a detector broken in one way fails the
check for that way."""

from dataclasses import dataclass

import numpy as np
import pytest

from bdob_gym import detectors, robots
from bdob_gym.detectors import check_detector
from bdob_gym.detectors.check import CHECKS
from bdob_gym.detectors.rob import ROB, RobParams
from bdob_gym.nominal import NominalModel

ROBOT = robots.make("planar2")
NOMINAL = NominalModel(ROBOT)


@pytest.mark.parametrize("name", detectors.names())
def test_every_builtin_detector_passes(name):
    det = detectors.make(name, ROBOT, nominal=NOMINAL)
    before = det.stop
    report = check_detector(det)
    assert report.passed, str(report)
    assert [c.name for c in report.checks] == list(CHECKS)
    assert all(c.status == "pass" for c in report.checks), str(report)
    assert det.stop is before  # the detector given is left as it was


class ScaledOffline(ROB):
    """Offline evaluation 1 % off the online steps."""

    name = "scaled_offline"

    def _run(self, rec, terms, start, stop):
        return 1.01 * super()._run(rec, terms, start, stop)


class ZeroesNaN(ROB):
    """Replaces a NaN by 0 before the base class sees it: the fault goes unreported."""

    name = "zeroes_nan"

    def update(self, t, q, dq, tau, tau_cmd=None, *, terms=None):
        clean = [None if v is None else np.nan_to_num(np.asarray(v, dtype=float)) for v in (q, dq, tau)]
        return super().update(t, *clean, tau_cmd, terms=terms)


class RemembersFirstSample(ROB):
    """Keeps the first torque it ever saw across resets (state made in __init__, not in _setup)."""

    name = "remembers_first"

    def __init__(self, *args, **kwargs):
        self.first = None
        super().__init__(*args, **kwargs)

    def _init(self, t, q, dq, tau, terms):
        if self.first is None:
            self.first = np.array(tau, dtype=float)
        return super()._init(t, q, dq, tau, terms) - self.first

    def _step(self, t, dt, q, dq, tau, tau_cmd, terms):
        return super()._step(t, dt, q, dq, tau, tau_cmd, terms) - self.first

    def _run(self, rec, terms, start, stop):
        if self.first is None:
            self.first = np.array(rec.tau[start], dtype=float)
        return super()._run(rec, terms, start, stop) - self.first


@dataclass(frozen=True)
class UncheckedParams(RobParams):
    scale: float = 1.0  # never validated


class UncheckedScale(ROB):
    """A parameter that takes any value (NaN included) without complaint."""

    name = "unchecked_scale"
    Params = UncheckedParams

    def _step(self, *args):
        return self.params.scale * super()._step(*args)

    def _init(self, *args):
        return self.params.scale * super()._init(*args)

    def _run(self, *args):
        return self.params.scale * super()._run(*args)


class HoldsALambda(ROB):
    """A closure in its state: it cannot be pickled."""

    name = "holds_lambda"

    def _setup(self):
        super()._setup()
        self.transform = lambda y: y


class WrongChannels(ROB):
    """Says it has 3 channels and returns 2."""

    name = "wrong_channels"

    @property
    def channels(self):
        return 3


@pytest.mark.parametrize(
    ("cls", "failing", "says", "alone"),
    [
        (ScaledOffline, "online_offline", "online and offline differ", True),
        # an unreported fault also makes the online steps differ from evaluate (which reports it)
        (ZeroesNaN, "fail_safe", "NaN in q: the output must raise the stop signal", False),
        (RemembersFirstSample, "reset", "after reset the outputs differ", True),
        (UncheckedScale, "parameters", "scale=nan is accepted", True),
        (HoldsALambda, "pickle", "pickling a fresh detector fails", True),
        (WrongChannels, "interface", "signal of a valid sample must be 3", False),  # the rest is skipped
    ],
)
def test_a_detector_broken_one_way_fails_that_check(cls, failing, says, alone):
    report = check_detector(cls(ROBOT, nominal=NOMINAL))
    assert not report.passed
    assert report[failing].status == "fail", str(report)
    assert says in report[failing].detail, str(report)
    assert f"FAIL  {failing}" in str(report)
    if alone:  # the other checks do not blame a fault that is not there
        assert [c.name for c in report.failures] == [failing], str(report)


def test_parameters_that_raise_the_wrong_error_or_name_nothing_fail():
    @dataclass(frozen=True)
    class TypeErrorParams(RobParams):
        scale: float = 1.0

        def __post_init__(self):
            super().__post_init__()
            if self.scale != self.scale:
                raise TypeError("bad")

    class Det(UncheckedScale):
        Params = TypeErrorParams

    assert (
        "raises TypeError, not ValueError" in check_detector(Det(ROBOT, nominal=NOMINAL))["parameters"].detail
    )

    @dataclass(frozen=True)
    class VagueParams(RobParams):
        scale: float = 1.0

        def __post_init__(self):
            super().__post_init__()
            if not isinstance(self.scale, float) or self.scale != self.scale:
                raise ValueError("a value is wrong")

    class Vague(UncheckedScale):
        Params = VagueParams

    assert "does not name 'scale'" in check_detector(Vague(ROBOT, nominal=NOMINAL))["parameters"].detail


def test_bad_arguments_raise_one_line():
    with pytest.raises(ValueError, match="det must be a bdob_gym Detector"):
        check_detector("rob")
    det = detectors.make("rob", ROBOT, nominal=NOMINAL)
    keti7 = detectors.make("rob", "keti7")
    from bdob_gym.detectors.check import synthetic_recording

    with pytest.raises(ValueError, match="recording must be a Recording of 2 joints"):
        check_detector(det, synthetic_recording(keti7))
