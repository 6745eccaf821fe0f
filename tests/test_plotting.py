import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from rlcourse.plotting import LiveLearningCurve, plot_learning_curve  # noqa: E402


def test_band_spans_the_seeds():
    ax = plot_learning_curve([0, 1, 2], [[0, 1, 2], [2, 3, 4]], label="two seeds")
    line = ax.get_lines()[0]
    assert line.get_ydata().tolist() == [1, 2, 3]
    band = ax.collections[0].get_paths()[0].vertices
    assert band[:, 1].min() == pytest.approx(0.0) and band[:, 1].max() == pytest.approx(4.0)


def test_one_run_has_no_band_and_bad_shapes_are_explained():
    ax = plot_learning_curve([0, 1], [5, 6])
    assert not ax.collections
    with pytest.raises(ValueError, match=r"returns must be \(T,\) or \(runs, T\)"):
        plot_learning_curve([0, 1, 2], [[1, 2]])


def test_live_curve_collects_points_outside_a_notebook():
    curve = LiveLearningCurve("test", target=1.0, every_s=0)
    for i in range(5):
        curve.add(i, i * i)
    fig = curve.close()
    assert curve.y == [0, 1, 4, 9, 16]
    assert list(fig.axes[0].get_lines()[0].get_ydata()) == [0, 1, 4, 9, 16]


def test_nan_points_are_gaps_without_warnings():
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ax = plot_learning_curve([0, 1, 2], [[np.nan, 1, 2], [np.nan, 3, 4]])
    assert np.isnan(ax.get_lines()[0].get_ydata()[0])


def test_training_signals_one_plot_per_signal_one_line_per_run():
    import matplotlib

    matplotlib.use("Agg")
    from rlcourse.plotting import Signal, plot_training_signals

    healthy = {"env_steps": [1, 2, 3], "approx_kl": [0.01, 0.02, 0.01], "entropy": [1.0, 0.9, 0.8]}
    broken = {"env_steps": [1, 2, 3], "approx_kl": [0.1, 0.3, 0.5], "entropy": [1.0, 0.5, 0.1]}
    fig = plot_training_signals({"healthy": healthy, "broken": broken},
                                [Signal("approx_kl", "KL", healthy=(0.0, 0.03), log=True), Signal("entropy", "entropy")])
    visible = [ax for ax in fig.axes if ax.get_visible()]
    assert [ax.get_title() for ax in visible] == ["KL", "entropy"]
    assert all(len(ax.get_lines()) == 2 for ax in visible)
    assert visible[0].get_yscale() == "log"


def test_training_signals_say_what_is_missing():
    import pytest

    from rlcourse.plotting import Signal, plot_training_signals

    with pytest.raises(KeyError, match="no field 'approx_kl'"):
        plot_training_signals({"run": {"env_steps": [1]}}, [Signal("approx_kl", "KL")])
    with pytest.raises(ValueError, match="has 1 entries but 'env_steps' has 2"):
        plot_training_signals({"run": {"env_steps": [1, 2], "x": [1]}}, [Signal("x", "x")])


def test_window_band_of_one_run_shows_where_it_is_noisy():
    y = np.r_[np.zeros(20), np.tile([0.0, 2.0], 10)]  # flat, then alternating 0 / 2
    ax = plot_learning_curve(np.arange(40), y, band="window")
    band = ax.collections[0].get_paths()[0].vertices
    assert band[:, 1].max() == pytest.approx(3.0) and band[:, 1].min() == pytest.approx(-1.0)  # 2 + 1 and 0 - 1
    half_width = np.abs(band[:, 1] - np.interp(band[:, 0], np.arange(40), y))
    assert np.min(half_width[(band[:, 0] >= 0) & (band[:, 0] < 10)]) == pytest.approx(0.0)  # no spread where flat


@pytest.mark.parametrize("band", ["windows", "Std", "", None])
def test_an_unknown_band_is_an_error_for_one_run_too(band):
    with pytest.raises(ValueError, match="band must be"):
        plot_learning_curve([0, 1], [5, 6], band=band)
