"""The shared numeric-input checks."""

import numpy as np
import pytest

from hybrid_collision.validation import is_finite_real


@pytest.mark.parametrize("value", [0, -3, 2.5, np.float64(1e-3), np.int32(7), np.float32(-2.0)])
def test_finite_reals_are_accepted(value):
    assert is_finite_real(value)


@pytest.mark.parametrize("value", [True, False, np.bool_(True), float("nan"), float("inf"), -np.inf, "1.0", None,
                                   [1.0], np.array([1.0]), 1 + 0j])
def test_everything_else_is_not_a_finite_real(value):
    assert not is_finite_real(value)
