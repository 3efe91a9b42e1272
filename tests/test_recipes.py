"""Named training recipes (training/recipes.toml): every one valid for its method, resolved once
with the options given winning, named in configs and on the command line, bad names refused."""

import pytest

from hybrid_collision.approximators import make_approximator
from hybrid_collision.training.recipes import _parse, apply_recipe, get_recipe, recipes
from hybrid_collision.cli import _train_options, build_parser
from hybrid_collision.config import parse_config
from hybrid_collision.errors import ConfigError
from hybrid_collision.learning import resolve_options


def test_every_recipe_makes_its_approximator():
    assert {"notch", "wide-band", "long-notch", "tangent", "restarted"} <= set(recipes())
    for recipe in recipes().values():
        assert recipe.description and recipe.options, recipe.name
        make_approximator(recipe.method, **recipe.options)  # every option is one of the method's parameters


def test_the_table1_recipes_hold_their_measured_settings():
    """The figures of benchmarks/approximator_probe.md were measured with these exact settings."""
    assert apply_recipe("mlp", {"recipe": "notch"}) == {"tune_temperature": 5e-4, "tune_depth_weight": 1000.0,
                                                        "tune_iter": 16000}
    assert apply_recipe("mlp", {"recipe": "long-notch"}) == {
        "tune_temperature": 5e-4, "tune_depth_weight": 1000.0, "tune_iter": [8000, 2000, 2000], "tune_band": 3.0,
        "tune_margin": 0.008}
    assert apply_recipe("mlp", {"recipe": "tangent"}) == {"tune_iter": [8000, 2000], "tune_tangent_weight": 1.0,
                                                          "tune_margin": 0.008}
    assert make_approximator("mlp", **apply_recipe("mlp", {"recipe": "restarted"})).tune_iter == (2000, 2000)


def test_options_given_win_and_the_recipe_is_not_changed():
    opts = resolve_options("mlp", {"recipe": "long-notch", "tune_margin": 0.0, "architecture": "[6,18,1]"})
    assert opts["tune_margin"] == 0.0 and opts["hidden"] == [18] and opts["tune_band"] == 3.0
    assert "recipe" not in opts
    opts["tune_iter"].append(1)
    assert get_recipe("long-notch").options["tune_iter"] == [8000, 2000, 2000]
    assert resolve_options("mlp", {"hidden": [8]}) == {"hidden": [8]}


def _pair_config(approximator: dict) -> dict:
    return {"name": "r", "robot": {"example_robot_data": "solo12"},
            "joint_space_pairs": [{"bodies_a": ["base_link"], "bodies_b": ["FL_UPPER_LEG"],
                                   "joints": ["FL_HAA", "FL_HFE"], "approximator": approximator}]}


def test_a_config_names_a_recipe():
    config = parse_config(_pair_config({"method": "mlp", "recipe": "notch", "hidden": [20]}))
    approx = config.joint_space_pairs[0].approximator
    assert resolve_options(approx.method, approx.options) == {"tune_temperature": 5e-4, "tune_depth_weight": 1000.0,
                                                              "tune_iter": 16000, "hidden": [20]}
    where = r"#1 \('base_link:FL_UPPER_LEG'\).approximator: "
    with pytest.raises(ConfigError, match=where + r"unknown recipe 'notches' \(did you mean 'notch'\?\)"):
        parse_config(_pair_config({"method": "mlp", "recipe": "notches"}))
    with pytest.raises(ConfigError, match="recipe 'notch' is for method 'mlp', not 'svr'"):
        parse_config(_pair_config({"method": "svr", "recipe": "notch"}))


def test_the_command_line_takes_a_recipe():
    args = build_parser().parse_args(["train", "ds.npz", "--method", "mlp", "-o", "a.npz", "--recipe", "tangent",
                                      "--tune-iter", "50"])
    assert _train_options(args) == {"recipe": "tangent", "tune_iter": [50]}
    assert resolve_options("mlp", _train_options(args))["tune_tangent_weight"] == 1.0


def test_bad_recipe_files_are_refused():
    with pytest.raises(ConfigError, match="recipe 'a' has base 'b', which is not a recipe"):
        _parse({"a": {"method": "mlp", "base": "b", "options": {}}}, "x.toml")
    with pytest.raises(ConfigError, match="which is a cycle"):
        _parse({"a": {"method": "mlp", "base": "b"}, "b": {"method": "mlp", "base": "a"}}, "x.toml")
    with pytest.raises(ConfigError, match="must be a table of method, description, options"):
        _parse({"a": {"method": "mlp", "tune_iter": 5}}, "x.toml")
    with pytest.raises(ConfigError, match=r"recipe 'a' \(svr\) is based on 'b' \(mlp\)"):
        _parse({"a": {"method": "svr", "base": "b"}, "b": {"method": "mlp"}}, "x.toml")


def test_the_tuning_settings_are_one_table():
    """LostRangeTuning's fields give the MLP's tune_* defaults and train's --tune-* flags (and their help)."""
    import inspect
    from dataclasses import fields

    from hybrid_collision.training.lost_range_tuning import LostRangeTuning
    from hybrid_collision.approximators.mlp import MLPApproximator

    defaults = {k: p.default for k, p in inspect.signature(MLPApproximator.__init__).parameters.items()}
    parser = build_parser()
    train = next(a for a in parser._subparsers._group_actions[0].choices.values() if a.prog.endswith(" train"))
    flags = {a.dest: a for a in train._actions}
    for f in fields(LostRangeTuning):
        name = "tune_" + ("iter" if f.name == "iterations" else f.name)
        assert defaults[name] == f.default, name
        assert flags[name].help.endswith(f"{f.metadata['help']} (default {f.default})"), name
    args = parser.parse_args(["train", "ds.npz", "--method", "mlp", "-o", "a.npz", "--tune-softness", "0.01",
                              "--tune-weight", "2"])
    assert _train_options(args) == {"tune_softness": 0.01, "tune_weight": 2.0}
