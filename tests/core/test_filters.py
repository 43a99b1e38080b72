import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from pvitune.control.filters import MovingAverage, moving_average, window_samples


def test_paper_windows_at_220_hz():
    assert window_samples(300, 220) == 66
    assert window_samples(60, 220) == 13
    assert window_samples(70, 220) == 15


def test_streaming_equals_batch_and_does_not_drift():
    rng = np.random.default_rng(0)
    x = rng.normal(1e6, 1.0, 20000)  # large offset: naive running sums drift here
    ma = MovingAverage(15)
    stream = np.array([ma.update(v) for v in x])
    np.testing.assert_allclose(stream, moving_average(x, 15), rtol=0, atol=1e-6)
    np.testing.assert_allclose(stream[-1], x[-15:].mean(), atol=1e-6)


@given(st.lists(st.floats(-1e3, 1e3), min_size=1, max_size=60), st.integers(1, 20))
def test_window_mean_is_mean_of_last_n(xs, n):
    ma = MovingAverage(n)
    for v in xs:
        out = ma.update(v)
    assert abs(out - np.mean(xs[-n:])) < 1e-9 * max(1.0, max(abs(v) for v in xs))
