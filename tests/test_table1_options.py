"""Table I options (pairs, search) and calibration settings through the training pipeline."""

import inspect
import json

import numpy as np
import pytest

from hybrid_collision.approximators import load_approximator
from hybrid_collision.training import calibrate_offset
from hybrid_collision.training.calibration import CalibrationSettings
from hybrid_collision.cli import main
from hybrid_collision.errors import ConfigError, InputError
from hybrid_collision.learning import pair_oracle, train_file, train_pair
from hybrid_collision_repro.table1 import PAIRS, run_table1

from test_table1 import TINY_OPTIONS, TINY_SIZES

FOURIER = {"n_coefficients": 26}
#: a search that costs a few hundred oracle calls
CHEAP_SEARCH = {"search_seeds": 2, "max_search_seeds": 2, "max_search_radius": 3.0, "search_iterations": 1,
                "search_children": 1}


@pytest.fixture(scope="module")
def shoulder(solo12, solo12_paper_config):
    from hybrid_collision.learning import sample_pair

    pair = solo12_paper_config.joint_space_pair("base_link:FL_UPPER_LEG")
    return pair, sample_pair(solo12, pair, seed=2, n_random=1500, n_surface=300, grid_resolution=24)


def _plain_shift(approx, ds) -> float:
    """The paper's shift: max of the raw fit over every colliding calibration point."""
    colliding = ds.q[: ds.n_random][ds.in_collision[: ds.n_random]]
    return float(approx.predict_raw(np.vstack([colliding, ds.surface_inside, ds.surface])).max())


# --- calibration settings -----------------------------------------------------------------------


def test_settings_defaults_are_calibrate_offsets():
    params = inspect.signature(calibrate_offset).parameters
    for name, value in CalibrationSettings().offset_kwargs().items():
        assert params[name].default == value, name


def test_margin_setting_reaches_the_calibration(shoulder):
    _, ds = shoulder
    plain = train_pair(ds, "fourier", FOURIER, calibration={"margin": "none"})
    assert plain.calibration.margin_kind == "none"
    assert plain.calibration.offset == pytest.approx(_plain_shift(plain.approximator, ds), abs=1e-12)
    default = train_pair(ds, "fourier", FOURIER)
    assert default.calibration.margin_kind == "tangent" and default.calibration.offset > plain.calibration.offset
    # nested in the approximator options (a config's approximator table); the argument wins per key
    nested = train_pair(ds, "fourier", {**FOURIER, "calibration": {"margin": "isotropic", "safety": 0.5}})
    assert nested.calibration.margin_kind == "isotropic" and nested.calibration.safety == 0.5
    both = train_pair(ds, "fourier", {**FOURIER, "calibration": {"margin": "isotropic", "safety": 0.5}},
                      calibration={"margin": "none"})
    assert both.calibration.margin_kind == "none" and both.settings.safety == 0.5


def test_search_budget_reaches_the_search(shoulder, solo12):
    pair, ds = shoulder
    oracle = pair_oracle(solo12, pair)
    small = train_pair(ds, "fourier", FOURIER, oracle=oracle, calibration=CHEAP_SEARCH)
    wider = train_pair(ds, "fourier", FOURIER, oracle=oracle, calibration={**CHEAP_SEARCH, "search_children": 3})
    assert small.calibration.margin_kind == "tangent+search"
    assert 0 < small.calibration.oracle_calls < wider.calibration.oracle_calls < 5000
    off = train_pair(ds, "fourier", FOURIER, oracle=oracle, calibration={"search": False})
    assert off.calibration.margin_kind == "tangent" and off.calibration.oracle_calls == 0


def test_unknown_or_bad_setting_is_named(shoulder, tmp_path):
    _, ds = shoulder
    with pytest.raises(ConfigError, match=r"'margn'.*valid: margin, safety, .*search_iterations"):
        train_pair(ds, "fourier", FOURIER, calibration={"margn": "none"})
    with pytest.raises(ConfigError, match=r"approximator options: calibration has unknown setting\(s\) 'budget'"):
        train_pair(ds, "fourier", {**FOURIER, "calibration": {"budget": 3}})
    with pytest.raises(ConfigError, match="safety must be a number ≥ 0"):
        train_pair(ds, "fourier", FOURIER, calibration={"safety": -1.0})
    with pytest.raises(ConfigError, match="margin must be one of"):
        train_pair(ds, "fourier", FOURIER, calibration={"margin": "wide"})
    ds.save(tmp_path / "ds.npz")
    with pytest.raises(ConfigError, match="'iterations'"):
        train_file(tmp_path / "ds.npz", "fourier", FOURIER, calibration={"iterations": 3}, out_path=tmp_path / "a.npz")


def test_config_approximator_table_reaches_the_calibration(shoulder, tmp_path):
    from importlib import resources

    import hybrid_collision as hc

    _, ds = shoulder
    text = (resources.files("hybrid_collision") / "robots" / "solo12.toml").read_text()
    fl = 'joints = ["FL_HAA", "FL_HFE"]'
    head, tail = text.split(fl, 1)
    tail = tail.replace('approximator = { method = "mlp", hidden = [8] }',
                        'approximator = { method = "fourier", n_coefficients = 26, calibration = { margin = "none" } }', 1)
    (tmp_path / "robot.toml").write_text(head + fl + tail)
    pair = hc.load_config(tmp_path / "robot.toml").joint_space_pair("base_link:FL_UPPER_LEG")
    assert pair.approximator.options["calibration"] == {"margin": "none"}
    result = train_pair(ds, pair.approximator.method, pair.approximator.options)
    assert result.calibration.margin_kind == "none" and result.approximator.n_params in (25, 26)


def test_train_cli_calibration_flags(shoulder, tmp_path, capsys):
    _, ds = shoulder
    ds.save(tmp_path / "ds.npz")
    argv = ["train", str(tmp_path / "ds.npz"), "--method", "fourier", "--n-coefficients", "26",
            "-o", str(tmp_path / "a.npz"), "--no-search", "--json"]
    assert main(argv + ["--calibration-margin", "none"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["calibration"]["margin_kind"] == "none" and out["calibration_settings"]["search"] is False
    assert out["offset"] == pytest.approx(out["calibration"]["base_offset"], abs=0)
    assert main(argv + ["--calibration-safety", "-1"]) == 2
    assert "safety must be a number ≥ 0" in capsys.readouterr().err


# --- table1: pairs and search -------------------------------------------------------------------


def test_table1_runs_only_the_pairs_asked_for(tmp_path):
    result = run_table1(out_dir=tmp_path, seed=0, jobs=1, progress=False, sizes=TINY_SIZES, options=TINY_OPTIONS,
                        search=False, c_timing=False, figures=False, pairs="talos")
    assert [(r["pair_key"], r["label"]) for r in result["rows"]] == [("talos", "[3,18,1]")]
    assert [d["pair_key"] for d in result["datasets"]] == ["talos"] and result["pairs"] == ["talos"]
    assert result["rows"][0]["calibration"] == "tangent" and result["rows"][0]["oracle_calls"] == 0
    saved = json.loads((tmp_path / "table1.json").read_text())
    assert [r["pair_key"] for r in saved["rows"]] == ["talos"]


def test_table1_search_with_settings_through_options(tmp_path):
    # Talos joints are bounded and its surface runs along the box: steps leaving the box are dropped,
    # so a shorter radius and a few more seeds and steps than CHEAP_SEARCH
    cheap = {**CHEAP_SEARCH, "max_search_radius": 0.3, "search_seeds": 8, "max_search_seeds": 8,
             "search_children": 2, "search_iterations": 3}
    options = {"mlp": {**TINY_OPTIONS["mlp"], "calibration": cheap}}
    result = run_table1(out_dir=tmp_path, seed=0, jobs=1, progress=False, sizes=TINY_SIZES, options=options,
                        search=["talos:mlp"], c_timing=False, figures=False, pairs=["talos"])
    (row,) = result["rows"]
    assert row["calibration"] == "tangent+search" and 0 < row["oracle_calls"] < 5000, row["oracle_calls"]


def test_table1_bad_pairs_and_search_rows(tmp_path):
    with pytest.raises(ConfigError, match="unknown pair\\(s\\) 'bogus'; valid pairs: solo12_2d, solo12_3d, talos"):
        run_table1(out_dir=tmp_path / "t", pairs=["solo12_2d", "bogus"])
    with pytest.raises(ConfigError, match="no pair given"):
        run_table1(out_dir=tmp_path / "t", pairs=[])
    with pytest.raises(ConfigError, match="'talos:gp'"):
        run_table1(out_dir=tmp_path / "t", search=["talos:gp"])
    for bad in (0, 1.5):
        with pytest.raises(InputError, match="jobs must be a positive integer"):
            run_table1(out_dir=tmp_path / "t", jobs=bad)
    assert not (tmp_path / "t").exists()  # checked before anything is written


def test_table1_cli_pairs(capsys):
    assert main(["table1", "--pairs", "bogus"]) == 2
    err = capsys.readouterr().err
    assert "unknown pair(s) 'bogus'" in err and all(key in err for key in PAIRS)
    with pytest.raises(SystemExit) as stop:
        main(["table1", "--help"])
    assert stop.value.code == 0
    out = capsys.readouterr().out
    assert "--pairs" in out and "--no-search" in out and "solo12_2d" in out


def test_train_cli_mlp_tuning_flags(shoulder, tmp_path, capsys):
    _, ds = shoulder
    ds.save(tmp_path / "ds.npz")
    base = ["train", str(tmp_path / "ds.npz"), "--method", "mlp", "--hidden", "4", "--max-iter", "40", "--no-search",
            "--json"]
    assert main(base + ["-o", str(tmp_path / "plain.npz"), "--tune-iter", "0"]) == 0
    plain = json.loads(capsys.readouterr().out)
    assert main(base + ["-o", str(tmp_path / "tuned.npz"), "--tune-iter", "30", "--max-samples", "1000"]) == 0
    tuned = json.loads(capsys.readouterr().out)
    assert plain["offset"] != tuned["offset"]
    a, b = load_approximator(tmp_path / "plain.npz"), load_approximator(tmp_path / "tuned.npz")
    assert (a.tune_iter, b.tune_iter, b.max_samples) == (0, 30, 1000)
    assert main(base + ["-o", str(tmp_path / "staged.npz"), "--tune-iter", "20", "10"]) == 0
    assert load_approximator(tmp_path / "staged.npz").tune_iter == (20, 10)  # two L-BFGS runs, kept in the file
    assert main(base + ["-o", str(tmp_path / "bad.npz"), "--tune-iter", "-1"]) == 2
    assert "tune_iter must be an integer ≥ 0" in capsys.readouterr().err
    notch = ["--tune-iter", "30", "--tune-temperature", "0.0005", "--tune-depth-weight", "1000", "--tune-band", "0.3",
             "--tune-tangent-weight", "0.1", "--tune-margin", "0.004"]
    assert main(base + ["-o", str(tmp_path / "notch.npz"), *notch]) == 0
    assert main(base + ["-o", str(tmp_path / "notch2.npz"), *notch, "--tune-threads", "2"]) == 0
    capsys.readouterr()
    c, c2 = load_approximator(tmp_path / "notch.npz"), load_approximator(tmp_path / "notch2.npz")
    assert (c.tune_temperature, c.tune_depth_weight, c.tune_band, c.tune_tangent_weight, c.tune_margin) == (
        0.0005, 1000.0, 0.3, 0.1, 0.004)
    q = np.random.default_rng(0).uniform(-np.pi, np.pi, (200, 2))
    assert c2.tune_threads == 2 and np.array_equal(c.predict(q), c2.predict(q))  # threads do not change the model
    assert main(base + ["-o", str(tmp_path / "bad.npz"), "--tune-threads", "0"]) == 2
    assert "tune_threads" in capsys.readouterr().err
    assert main(base + ["-o", str(tmp_path / "bad.npz"), "--tune-depth-weight", "-1"]) == 2
    assert "depth_weight" in capsys.readouterr().err


def test_row_options_layering():
    """A row's options: its own, the mode's per-pair training budget, the row's own budget for that mode, the caller's."""
    from hybrid_collision_repro.table1 import FULL_OPTIONS, QUICK_OPTIONS, ROWS, _row_options

    row = next(r for r in ROWS if r.pair == "solo12_3d" and r.options.get("hidden") == [48, 18])
    full = _row_options(row, False, None)
    assert full == {**row.options, **FULL_OPTIONS["solo12_3d"]["mlp"], **row.full_options} and full["hidden"] == [48, 18]
    assert _row_options(row, True, None) == {**row.options, **QUICK_OPTIONS["solo12_3d"]["mlp"]}
    mine = _row_options(row, False, {"mlp": {"max_iter": 7, "hidden": [5]}, "svr": {"C": 1.0}})
    assert mine["max_iter"] == 7 and mine["hidden"] == [5] and "C" not in mine
    two_d = next(r for r in ROWS if r.pair == "solo12_2d" and r.method == "mlp")
    assert _row_options(two_d, False, None) == {**two_d.options, **two_d.full_options}  # no 2-D pair budget in full
    assert _row_options(two_d, True, None) == {**two_d.options, **QUICK_OPTIONS["solo12_2d"]["mlp"]}
    # a row's own quick budget wins over its options in --quick only, and the caller's over both
    notch = next(r for r in ROWS if r.quick_options)
    quick = _row_options(notch, True, None)
    assert quick == {**notch.options, **QUICK_OPTIONS[notch.pair]["mlp"], **notch.quick_options}
    assert quick != _row_options(notch, False, None)
    assert _row_options(notch, True, {"mlp": {"tune_iter": 3}})["tune_iter"] == 3
    # a row's own full-run recipe wins over the pair's full budget, in the full run only
    long = next(r for r in ROWS if r.full_options)
    full_budget, quick_budget = FULL_OPTIONS.get(long.pair, {}).get("mlp", {}), QUICK_OPTIONS[long.pair]["mlp"]
    assert _row_options(long, False, None) == {**long.options, **full_budget, **long.full_options}
    assert _row_options(long, True, None) == {**long.options, **quick_budget, **long.quick_options}
    assert _row_options(long, False, {"mlp": {"tune_iter": 3}})["tune_iter"] == 3


def test_every_row_recipe_builds_its_approximator():
    """Each row's options, quick and full, are valid constructor settings (a mistyped recipe fails here, not
    an hour into the full run)."""
    from hybrid_collision.approximators.io import make_approximator
    from hybrid_collision_repro.table1 import ROWS, _row_options

    for row in ROWS:
        for quick in (True, False):
            make_approximator(row.method, **_row_options(row, quick, None))
