"""``bdob-gym reproduce --quick``: the report is complete and states every target, met or not."""

import json

from bdob_gym.cli import main


def test_reproduce_quick_writes_the_table_and_figures(tmp_path, capsys):
    out = tmp_path / "repro"
    assert main(["reproduce", "--quick", "--out", str(out)]) == 0
    result = json.loads((out / "paper.json").read_text())
    assert len(result["targets"]) == 10 and all(isinstance(t["met"], bool) for t in result["targets"])
    assert [row["n"] for row in result["table1"]] == [2, 3, 4, 5, 6, 7]
    assert all(row["fraction_below"]["tau_err"] >= 0.99 for row in result["table1"])
    assert result["experiment"]["collisions"] >= 5 and result["simulation"]["bdob_detected"] >= 1
    text = (out / "REPRODUCTION.md").read_text()
    assert text.count("| yes |") + text.count("| **no** |") == 10
    for name in ("fig2_simulation.png", "fig5_experiment.png", "table1_spectrum.png"):
        assert (out / name).stat().st_size > 10_000
    assert "Reproduction of Jung et al. 2014" in capsys.readouterr().out
