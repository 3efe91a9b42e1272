"""The shared numeric-input checks."""

import numpy as np
import pytest

from hybrid_collision.errors import InputError
from hybrid_collision.validation import as_finite_array, is_finite_real


@pytest.mark.parametrize("value", [0, -3, 2.5, np.float64(1e-3), np.int32(7), np.float32(-2.0)])
def test_finite_reals_are_accepted(value):
    assert is_finite_real(value)


@pytest.mark.parametrize("value", [True, False, np.bool_(True), float("nan"), float("inf"), -np.inf, "1.0", None,
                                   [1.0], np.array([1.0]), 1 + 0j])
def test_everything_else_is_not_a_finite_real(value):
    assert not is_finite_real(value)


@pytest.mark.parametrize("value, message", [
    ([True, False], "q must be a numeric array of real numbers, got booleans"),
    ([1 + 2j, 0], "complex numbers (the imaginary part would be lost)"),
    (["0.5", "1"], "q must be a numeric array of real numbers, got text"),
    ("0.5", "got text"),
    (None, "numeric array, got NoneType"),
    ([0.5, None], "it holds None"),
    ([[1.0, 2.0], [3.0]], "numeric array"),
    ([0.0, float("nan")], "non-finite value (NaN or inf) at index (1,)"),
])
def test_arrays_of_anything_but_real_numbers_are_refused(value, message):
    with pytest.raises(InputError) as err:
        as_finite_array(value, "q")
    assert message in str(err.value)


def test_real_numbers_of_any_type_become_float64():
    for value in ([1, 2], np.array([1, 2], dtype=np.int8), np.array([1.0, 2.0], dtype=np.float32), (1, 2.0)):
        arr = as_finite_array(value, "q", 2)
        assert arr.dtype == np.float64 and arr.tolist() == [1.0, 2.0]
    with pytest.raises(InputError, match=r"shape \(\.\.\., 3\), got \(2,\)"):
        as_finite_array([1, 2], "q", (3, 3))  # one length asked twice is named once
