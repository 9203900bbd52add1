"""Figures read as a reader reads them: every detector told apart, labels that do not overprint, tick
labels that differ, legends for the onset and threshold lines, strip panels titled in seconds."""

import matplotlib

matplotlib.use("Agg")
import matplotlib.figure
import matplotlib.pyplot as plt
import numpy as np
import pytest

from bdob_gym.benchmark import plots
from bdob_gym.paper import ablation_report, reproduce
from bdob_gym.rl import evaluate as rl_evaluate

NAMES = ["fixed_band_dob", "rob", "bdob", "dob", "energy", "torque_threshold"]


@pytest.fixture
def saved_figures(monkeypatch):
    """The figures the code saves, kept open for inspection."""
    figures = []
    original = matplotlib.figure.Figure.savefig

    def keep(self, *args, **kwargs):
        figures.append(self)
        return original(self, *args, **kwargs)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", keep)
    monkeypatch.setattr(plt, "close", lambda fig=None: None)
    yield figures
    for fig in figures:
        plt.close(fig)


def test_every_detector_has_its_own_line_style_and_marker():
    looks = plots.styles([*NAMES, "a", "b"])
    pairs = {(look["marker"], str(look["ls"])) for look in looks.values()}
    assert len(pairs) == len(looks)
    assert len({look["marker"] for look in looks.values()}) == len(looks)
    # later curves are drawn above and thinner, so one lying on another still shows the one below
    orders = [looks[n]["zorder"] for n in NAMES]
    widths = [looks[n]["lw"] for n in NAMES]
    assert orders == sorted(orders) and widths == sorted(widths, reverse=True)


def _table():
    return [
        {
            "detector": name,
            "roc": [{"false_positive_rate": 0.0, "detection_rate": 0.5}],  # all on one curve
            "roc_auc": 0.75,
            "delay_ms_median": 4.0 if i < 3 else 20.0,  # three detectors share one point
            "false_alarms_per_hour": 0.0,
        }
        for i, name in enumerate(NAMES)
    ]


def test_roc_and_false_alarms_name_every_detector_in_a_legend_without_overprinted_labels(
    tmp_path, saved_figures
):
    plots.roc(tmp_path, _table())
    plots.false_alarms_vs_delay(tmp_path, _table())
    roc_ax, fa_ax = (fig.axes[0] for fig in saved_figures)
    assert [line.get_label().split()[0] for line in roc_ax.get_lines()] == NAMES
    assert len({(line.get_linestyle(), line.get_marker()) for line in roc_ax.get_lines()}) == len(NAMES)
    assert not fa_ax.texts  # no labels beside the points, which overprint where points coincide
    legend = [t.get_text().split()[0] for t in fa_ax.get_legend().get_texts()]
    assert legend == NAMES
    assert (tmp_path / "roc.png").is_file() and (tmp_path / "false_alarms_vs_delay.png").is_file()


def test_a_sweep_whose_values_differ_by_float_noise_has_distinct_tick_labels():
    fig, ax = plt.subplots()
    ax.plot([0, 1, 2], [ablation_report._plotted(v) for v in (5.0, 5.0, 5.0 + 1e-12)])
    ax.plot([1], [5.0 + 1e-12])  # an unrounded point, as the paper's star was
    ablation_report._readable_range(ax)
    ax.yaxis.set_major_formatter(matplotlib.ticker.FormatStrFormatter("%g"))
    fig.canvas.draw()
    labels = [t.get_text() for t in ax.get_yticklabels() if t.get_text()]
    plt.close(fig)
    assert len(labels) >= 3 and len(set(labels)) == len(labels)
    assert ablation_report._plotted(None) != ablation_report._plotted(None)  # NaN


class _Contact:
    onset, region, link = 1.005, "hand", "link1"


def test_fig2_and_fig5_name_their_onset_and_threshold_lines(tmp_path, saved_figures):
    t = np.linspace(0.0, 2.0, 2001)
    two = np.column_stack([np.sin(t), np.cos(t)])
    seven = np.tile(np.sin(t)[:, None], (1, 7))
    table = [{"n": 2, "paper_bound_w_max": 2, "highest_99_9_w_max": {"tau_err": 1.0, "M": 1.2}}]
    reproduce._figures(
        tmp_path, (t, two, two, _Contact()), (t, seven, seven, seven, np.ones(7), _Contact()), table
    )
    fig2, fig5 = saved_figures[:2]
    for fig in (fig2, fig5):
        entries = " ".join(t.get_text() for legend in fig.legends for t in legend.get_texts())
        assert "contact onset" in entries and "threshold" in entries, entries
    assert (tmp_path / "fig2_simulation.png").is_file() and (tmp_path / "fig5_experiment.png").is_file()


def test_strip_panels_are_titled_with_the_episode_time(tmp_path, saved_figures):
    frames = rl_evaluate.EpisodeFrames(
        [np.full((8, 12, 3), i * 20, dtype=np.uint8) for i in range(11)], [0.1 * i for i in range(11)]
    )
    rl_evaluate.save_strip(frames, tmp_path / "strip.png", panels=6)
    titles = [ax.get_title() for ax in saved_figures[0].axes]
    assert titles[0] == "t = 0.00 s" and titles[-1] == "t = 1.00 s (end)"
    assert all(title.startswith("t = ") and "step" not in title for title in titles)
    with pytest.raises(ValueError, match="times_s"):
        rl_evaluate.save_strip(frames, tmp_path / "x.png", times_s=[0.0])
