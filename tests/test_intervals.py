"""Wilson score intervals: known values (a test that can fail, unlike "the interval holds its point")."""

import pytest

from lerobot_policy_neon.evaluation.intervals import wilson


def test_wilson_interval_matches_known_values():
    assert wilson(5, 10) == pytest.approx((0.2366, 0.7634), abs=1e-4)  # the textbook 5 of 10
    assert wilson(0, 2) == pytest.approx((0.0, 0.6576), abs=1e-4)
    assert wilson(0, 0) == (0.0, 0.0)
