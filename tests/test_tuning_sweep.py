"""benchmarks/tuning_sweep.py: a bad variant is refused, naming the key or value and the valid ones;
``--save-dir`` keeps the very model whose figures it prints, and that model is the one
``MLPApproximator.fit`` gives with the same settings (so a sweep figure stands for table1's row)."""

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from hybrid_collision.approximators import MLPApproximator, load_approximator
from hybrid_collision.training.pipeline import _box_periodic, grid_metrics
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


@pytest.mark.parametrize("stages", ["[]", '{"iterations": 5}', "[3]"])
def test_stages_must_be_a_non_empty_list_of_objects(stages):
    with pytest.raises(SystemExit, match="must be a non-empty list of JSON objects"):
        sweep.parse_variant('{"stages": %s}' % stages)


def test_bad_value_is_an_input_error():
    with pytest.raises(InputError, match="softness > 0"):
        sweep.parse_variant('{"softness": -1}')


@pytest.fixture
def small_dataset(solo12, solo12_paper_config, tmp_path):
    from hybrid_collision.learning import sample_pair

    pair = solo12_paper_config.joint_space_pair("base_link:FL_UPPER_LEG")
    path = tmp_path / "ds.npz"
    ds = sample_pair(solo12, pair, seed=2, n_random=1500, n_surface=300, grid_resolution=25)
    ds.save(path)
    return ds, path


def _grid_shift_loss(model, grid) -> float:
    """Lost range at the model's maximum over the colliding grid nodes, from the grid alone."""
    raw = model.predict_raw(grid.q)
    colliding = np.asarray(grid.in_collision, dtype=bool).ravel()
    return 100.0 * float(np.mean(raw[~colliding] <= raw[colliding].max()))


def test_save_dir_keeps_the_measured_model(small_dataset, tmp_path, monkeypatch, capsys):
    ds, path = small_dataset
    argv = ["tuning_sweep.py", str(path), "--hidden", "6", "--max-iter", "60", "--plain",
            "--cache-dir", str(tmp_path / "cache"), "--save-dir", str(tmp_path / "models"),
            '{"label": "a b", "iterations": 20}',
            '{"label": "short", "tangent_weight": 1.0, "margin": 0.01, "stages": [{"iterations": 5}, {"iterations": 3}]}']
    monkeypatch.setattr(sys, "argv", argv)
    sweep.main()
    printed = [json.loads(line) for line in capsys.readouterr().out.splitlines() if '"label"' in line]
    assert [p["label"] for p in printed] == ["a b", "short"]
    for row, name in zip(printed, ("a-b", "short")):
        model = load_approximator(tmp_path / "models" / f"{name}.npz")
        assert round(model.offset, 4) == row["offset"]
        assert round(grid_metrics(model, ds.grid).lost_range_pct, 4) == row["lost_range_pct"]
        assert round(_grid_shift_loss(model, ds.grid), 4) == row["lost_at_grid_shift_pct"]
    box, periodic = _box_periodic(ds)
    direct = MLPApproximator((6,), box=box, periodic=periodic, max_iter=60, tune_iter=(5, 3), tune_tangent_weight=1.0,
                             tune_margin=0.01).fit(ds.q, ds.d, surface=ds.surface, surface_normal=ds.surface_normal)
    for a, b in zip(direct.weights_ + direct.biases_, model.weights_ + model.biases_):
        np.testing.assert_array_equal(a, b)
    monkeypatch.setattr(sys, "argv", argv[:-2] + ['{"label": "x"}', '{"label": "X"}'])
    with pytest.raises(SystemExit, match="distinct label"):
        sweep.main()


def test_tune_on_grid_trains_on_the_grid(small_dataset, tmp_path, monkeypatch, capsys):
    ds, path = small_dataset
    argv = ["tuning_sweep.py", str(path), "--hidden", "6", "--max-iter", "60", "--plain",
            "--cache-dir", str(tmp_path / "cache"), "--save-dir", str(tmp_path / "models"), '{"label": "s", "iterations": 20}']
    runs = {}
    for flag in ([], ["--tune-on-grid", "400"]):
        monkeypatch.setattr(sys, "argv", argv + flag)
        sweep.main()
        runs[bool(flag)] = [json.loads(line) for line in capsys.readouterr().out.splitlines() if '"label"' in line][0]
        model = load_approximator(tmp_path / "models" / "s.npz")
        assert round(_grid_shift_loss(model, ds.grid), 4) == runs[bool(flag)]["lost_at_grid_shift_pct"]
    assert runs[True]["rmse_near"] != runs[False]["rmse_near"]  # other rows, another model
    monkeypatch.setattr(sys, "argv", argv + ["--tune-on-grid", "0"])
    with pytest.raises(SystemExit, match="--tune-on-grid needs a row count"):
        sweep.main()
