import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from transport.figstyle import readable_log_ticks


def _minor_labels(ax):
    ax.figure.canvas.draw()
    return [t.get_text() for t in ax.xaxis.get_minorticklabels() if t.get_text()]


def test_short_log_axis_labels_minor_ticks_at_2_and_5_only():
    fig, ax = plt.subplots()
    ax.loglog([0.13, 2.0], [1, 2])  # 1.2 decades: matplotlib labels 2, 3, 4, 6 x 10^-1 ...
    assert len(_minor_labels(ax)) > 2
    readable_log_ticks(fig)
    labels = _minor_labels(ax)
    assert labels and all(("2" in s or "5" in s) and "3" not in s and "4" not in s
                          for s in labels), labels
    plt.close(fig)


def test_long_log_axis_and_linear_axes_are_left_alone():
    fig, (a, b) = plt.subplots(1, 2)
    a.loglog([1e-6, 1.0], [1, 2])
    b.plot([0, 1], [0, 1])
    before = (type(a.xaxis.get_minor_formatter()), type(b.xaxis.get_minor_formatter()))
    readable_log_ticks(fig)
    assert (type(a.xaxis.get_minor_formatter()), type(b.xaxis.get_minor_formatter())) == before
    plt.close(fig)


def test_an_axis_within_one_decade_keeps_two_or_three_labels():
    fig, ax = plt.subplots()
    ax.loglog([0.025, 0.07], [1, 2])  # the flow-drag convergence axis
    readable_log_ticks(fig)
    labels = _minor_labels(ax)
    assert 2 <= len(labels) <= 3, labels
    plt.close(fig)


def test_chosen_ticks_are_left_alone():
    from matplotlib.ticker import NullFormatter

    fig, (a, b) = plt.subplots(1, 2)
    for ax in (a, b):
        ax.loglog([0.9, 25.0], [1, 2])
    a.set_xticks([1, 4, 20], ["1", "4", "20"])        # the author's ticks
    b.xaxis.set_minor_formatter(NullFormatter())      # the author's choice of no minor labels
    readable_log_ticks(fig)
    assert _minor_labels(a) == [] or all(s in ("", "1", "4", "20") for s in _minor_labels(a))
    assert _minor_labels(b) == []
    plt.close(fig)
