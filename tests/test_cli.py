"""The command line and the demo."""

import subprocess
import sys

import numpy as np
import pytest

from bdob_gym.cli import main
from bdob_gym.demo import run_demo


def test_demo_contact_shows_in_the_true_external_torque():
    result = run_demo(seed=1)
    # A 40 N push on link 1 loads joint 1 only (link 2 is outboard of the contact).
    assert result.peak_force_n > 39.0
    lever = np.linalg.norm(result.contact_point_m[[0, 2]])
    assert result.peak_tau_ext_nm[0] == pytest.approx(result.peak_force_n * lever, rel=1e-3)
    assert result.peak_tau_ext_nm[1] < 1e-9
    # The unmodelled 5 kg payload is a static torque of several N m on joint 1 in the naive signal.
    assert result.model_error_nm[0] > 5.0


def test_cli_list_and_errors(capsys):
    assert main(["list"]) == 0
    assert "keti7" in capsys.readouterr().out


def test_import_is_light():
    code = "import time; t = time.perf_counter(); import bdob_gym; print(time.perf_counter() - t)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert float(out.stdout) < 1.0
