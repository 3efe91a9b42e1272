"""``build --jobs N``: the learned pairs are built side by side in N processes (sources, then the
mirrors of their fits), and the model is the one a single process builds, bit for bit."""

import numpy as np
import pytest

from hybrid_collision.build import build_model
from hybrid_collision.config import parse_config
from hybrid_collision.errors import HybridCollisionError
from hybrid_collision.jointspace.symmetry import LEG_SIGNS

from _configs import builtin_dict


def _two_sources_two_mirrors():
    """Solo12's four shoulders, tiny: FL and HL trained, FR and HR mirrors of FL (the mirrors'
    group runs side by side too)."""
    data = builtin_dict("solo12_paper")
    pairs = []
    for pair in data["joint_space_pairs"]:
        leg = pair["joints"][0].split("_")[0]
        pair.update(n_random=400, n_surface=80, grid=20)
        pair["approximator"] = {"method": "mlp", "hidden": [4], "max_iter": 100, "refine_rounds": 0, "tune_iter": 50}
        pair.pop("mirror_of", None)
        pair.pop("mirror_signs", None)
        if leg in ("FR", "HR"):
            pair["mirror_of"] = "base_link:FL_UPPER_LEG"
            pair["mirror_signs"] = list(LEG_SIGNS[leg][:2])
        pairs.append(pair)
    data["joint_space_pairs"] = pairs
    return parse_config(data)


def test_pairs_side_by_side_build_the_same_model():
    config = _two_sources_two_mirrors()
    one = build_model(config, seed=3, jobs=1, progress=False, calibration_search=False, pose_rounds=0)
    two = build_model(config, seed=3, jobs=2, progress=False, calibration_search=False, pose_rounds=0)
    assert one.pair_names == two.pair_names
    q = np.random.default_rng(0).uniform(-np.pi, np.pi, (300, 12))
    a, b = one.evaluate(q), two.evaluate(q)
    np.testing.assert_array_equal(a.distances, b.distances)
    np.testing.assert_array_equal(a.jacobians, b.jacobians)
    assert list(one.info["pairs"]) == list(two.info["pairs"])
    for name, summary in one.info["pairs"].items():
        other = two.info["pairs"][name]
        assert summary["offset"] == other["offset"] and summary.get("mirror_of") == other.get("mirror_of")
    sources = {p.name: p.source for p in two.learned_pairs}
    assert sources == {f"base_link:{leg}_UPPER_LEG": f"base_link:{'HL' if leg == 'HL' else 'FL'}_UPPER_LEG"
                       for leg in ("FL", "FR", "HL", "HR")}


@pytest.mark.parametrize("jobs", [0, -1, 1.5, "2", True])
def test_bad_jobs_are_refused_before_any_work(jobs):
    with pytest.raises(HybridCollisionError, match="jobs"):
        build_model(_two_sources_two_mirrors(), jobs=jobs, progress=False)
