"""Collision detectors: each turns joint signals and the nominal model into a per-joint estimate of the
external torque and a stop signal.

    >>> from bdob_gym import detectors
    >>> det = detectors.make("bdob", "keti7")            # adaptive BdDOB, defaults
    >>> out = det.reset(0.0, q, dq, tau)                  # first sample
    >>> out = det.update(0.001, q, dq, tau, tau_cmd)      # every control step
    >>> out.signal, out.threshold, out.alarm, out.fault

Built-ins: ``rob``, ``dob``, ``fixed_band_dob``, ``bdob``, ``energy``, ``torque_threshold``; third-party
detectors by ``module:Class`` or the entry-point group ``bdob_gym.detectors``; `check_detector` tells a
plug-in's author whether it keeps the interface's contract. ``make(name, robot, monitor=True)`` adds the
shared sensor-fault monitor (`FaultMonitor`: dropouts, stuck channels, spikes, drifts).
"""

from bdob_gym.detectors.bank import DetectorBank
from bdob_gym.detectors.base import Detector, DetectorOutput, OfflineResult, Recording, StopRule
from bdob_gym.detectors.calibration import calibrate, peak_signal
from bdob_gym.detectors.check import check_detector
from bdob_gym.detectors.monitor import FaultMonitor, FaultMonitorParams
from bdob_gym.detectors.registry import detector_class, make, names

__all__ = [
    "Detector",
    "DetectorBank",
    "DetectorOutput",
    "FaultMonitor",
    "FaultMonitorParams",
    "OfflineResult",
    "Recording",
    "StopRule",
    "calibrate",
    "check_detector",
    "detector_class",
    "make",
    "names",
    "peak_signal",
]
