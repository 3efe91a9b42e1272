"""benchmarks/tuning_sweep.py: a bad variant is refused, naming the key or value and the valid ones."""

import importlib.util
from pathlib import Path

import pytest

from hybrid_collision.errors import InputError

_PATH = Path(__file__).resolve().parents[1] / "benchmarks" / "tuning_sweep.py"
_spec = importlib.util.spec_from_file_location("tuning_sweep", _PATH)
sweep = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(sweep)


def test_good_variant_parses():
    v = sweep.parse_variant('{"label": "T", "temperature": 0.0005, "stages": [{"softness": 0.002}]}')
    assert v["temperature"] == 0.0005 and v["stages"] == [{"softness": 0.002}]


@pytest.mark.parametrize("spec, words", [
    ("x", "not JSON"),
    ("[1]", "must be a JSON object"),
    ('{"temp": 1}', "unknown key(s) ['temp']"),
    ('{"stages": [{"x": 1}]}', "unknown key(s) ['x']"),
])
def test_bad_variant_is_named(spec, words):
    with pytest.raises(SystemExit) as err:
        sweep.parse_variant(spec)
    assert words in str(err.value) and "temperature" in str(err.value)


def test_bad_value_is_an_input_error():
    with pytest.raises(InputError, match="softness > 0"):
        sweep.parse_variant('{"softness": -1}')
