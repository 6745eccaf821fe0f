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
