"""The frequency boundary of Table 1, measured on roll-pitch chains n = 2..7."""

import numpy as np
import pytest

from bdob_gym.analysis import _energy_spectrum, boundary_check, frequency_boundary, roll_pitch_chain


@pytest.mark.parametrize("n", [2, 3, 4, 5, 6, 7])
def test_table1_holds_numerically(n, tmp_path):
    report = boundary_check(roll_pitch_chain(n, tmp_path), model_error="paper", w_max=1.0, seed=n)
    assert report.boundary == 2 * (n - 1)
    for term in ("M", "C", "G", "tau_err"):
        assert report.fraction_below[term] >= 0.99, (term, report.fraction_below)
    # not trivially: the error does oscillate, at a good fraction of w_max
    assert report.highest["tau_err"] > 0.3


def test_spectrum_sees_energy_above_a_boundary():
    dt = 5e-3
    t = np.arange(0, 60, dt)
    freq, power = _energy_spectrum((np.sin(1.0 * t) + np.sin(20.0 * t))[:, None], dt)
    below = power[freq <= 10.0].sum() / power.sum()
    assert below == pytest.approx(0.5, abs=0.02)


def test_boundary_formula_and_validation():
    assert frequency_boundary(7, 0.5) == 6.0
    with pytest.raises(ValueError, match="n must be a positive integer"):
        frequency_boundary(0, 1.0)
    with pytest.raises(ValueError, match="w_max"):
        frequency_boundary(3, -1.0)
    with pytest.raises(ValueError, match="n must be an integer in 1..7"):
        roll_pitch_chain(9)
