"""Section 6.2's time to criterion, on hand-made metric series."""
import numpy as np

from manip.runs.convergence import time_to_criterion


def test_time_to_criterion_is_the_end_of_the_first_span_below_the_line():
    t = np.arange(1, 11) * 10.0  # ten 10 s windows
    u = np.array([[100, 100, 100], [50, 9, 100], [8, 9, 100], [8, 12, 100], [8, 12, 100],
                  [8, 8, 100], [8, 8, 100], [8, 8, 9], [8, 8, 9], [8, 8, 9]], dtype=float)
    ref = np.array([100.0, 100.0, 100.0])
    # spans of one window: the first window at or below 10
    assert time_to_criterion(t, u, ref, span=10) == [30.0, 20.0, 80.0]
    # spans of two windows: the mean of two consecutive windows at or below 10
    assert time_to_criterion(t, u, ref, span=20) == [40.0, 30.0, 90.0]
    # a larger reference lowers the bar; one never reached gives None
    assert time_to_criterion(t, u, np.array([600.0, 1.0, 100.0]), span=20) == [30.0, None, 90.0]
    assert time_to_criterion(t[:0], u[:0], ref) == [None, None, None]
