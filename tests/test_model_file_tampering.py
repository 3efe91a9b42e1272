"""Model files edited with a recomputed checksum are validated as strictly as a built model: each
inconsistency is refused by name, on load, before any evaluation or C generation."""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

import hybrid_collision as hc
from hybrid_collision.files import state_digest as _digest

SHIPPED = Path(str(resources.files("hybrid_collision") / "robots" / "solo12_model.npz"))


def _tampered(tmp_path: Path, change_meta=None, change_arrays=None) -> Path:
    with np.load(SHIPPED, allow_pickle=False) as npz:
        arrays = {k: npz[k] for k in npz.files}
    meta = json.loads(str(arrays.pop("meta")))
    if change_meta:
        change_meta(meta)
    if change_arrays:
        change_arrays(arrays)
    meta["sha256"] = _digest(meta, arrays)
    out = tmp_path / "tampered.npz"
    np.savez(out, meta=np.array(json.dumps(meta)), **arrays)
    return out


def _learned(index, key, value):
    def change(meta):
        meta["learned_pairs"][index][key] = value
    return change


CASES = {
    # learned pair 0: the FL shoulder (HAA, HFE); 2: FR's, its mirror
    "signs of the wrong length": (_learned(2, "signs", [-1.0, 1.0, 1.0]), None, "signs"),
    "a sign that is not ±1": (_learned(2, "signs", [-0.5, 1.0]), None, "must be ±1"),
    "a joint listed twice": (_learned(0, "joints", ["FL_HAA", "FL_HAA"]), None, "distinct"),
    "a joint too many for the network": (_learned(0, "joints", ["FL_HAA", "FL_HFE", "FL_KFE"]), None, "signs"),
    "a pair listed twice, reversed": (
        lambda m: m["capsule_pairs"].append(list(reversed(m["capsule_pairs"][0]))), None, "listed twice"),
    "a body paired with itself": (
        lambda m: m["capsule_pairs"].__setitem__(0, ["FL_UPPER_LEG", "FL_UPPER_LEG"]), None, "with itself"),
    "a negative stiffness": (None, lambda a: a.__setitem__("gains_ke", -a["gains_ke"]), "negative"),
    "a negative threshold": (None, lambda a: a["gains_d0"].__setitem__(3, -0.05), "negative d0 disables"),
    "an absurd stiffness": (None, lambda a: a["gains_ke"].__setitem__(0, 1e300), "must be within [0, 1e+09]"),
    "an absurd network weight": (None, lambda a: a["approx1/W0"].__setitem__((0, 0), 1e300), "beyond ±1e+08"),
    "an absurd offset": (lambda m: m["approximators"][2].__setitem__("offset", 1e300), None, "beyond ±1e+08"),
    "a capsule a kilometre long": (
        lambda m: m["capsules"]["FL_UPPER_LEG"].__setitem__("b", [0.0, 0.0, -5e3]), None, "within ±1000 m"),
    "a non-finite damping": (None, lambda a: a["gains_kv"].__setitem__(0, np.inf), "finite"),
    "a gain per pair missing": (None, lambda a: a.__setitem__("gains_d0", a["gains_d0"][:-1]), "one finite"),
    "a zero torque limit": (lambda m: m.__setitem__("torque_limit", 0.0), None, "torque_limit"),
    "a robot file that is not a URDF": (
        lambda m: m.__setitem__("robot", {"urdf": "/etc/passwd"}), None, "is not a .urdf or .xml file"),
    "a robot URDF that does not exist": (
        lambda m: m.__setitem__("robot", {"urdf": "/nonexistent/robot.urdf"}), None, "not a .urdf"),
    "two robot sources": (
        lambda m: m["robot"].__setitem__("urdf", "x.urdf"), None, "exactly one of"),
    "an unknown robot key": (lambda m: m["robot"].__setitem__("script", "rm -rf"), None, "not a robot source"),
    "package dirs that are not folders": (
        lambda m: m["robot"].__setitem__("package_dirs", ["/nonexistent"]), None, "package_dirs"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_tampered_model_file_is_refused_by_name(tmp_path, case):
    change_meta, change_arrays, message = CASES[case]
    path = _tampered(tmp_path, change_meta, change_arrays)
    with pytest.raises(hc.ModelFileError) as err:
        hc.load_model(path, backend="numpy")
    assert message in str(err.value) and "tampered.npz" in str(err.value), str(err.value)


def test_an_untouched_rewrite_still_loads(tmp_path):
    """The tampering helper itself changes nothing when asked to change nothing."""
    model = hc.load_model(_tampered(tmp_path), backend="numpy")
    q = np.random.default_rng(0).uniform(-np.pi, np.pi, (10, 12))
    np.testing.assert_array_equal(model.evaluate(q).distances,
                                  hc.load_model("solo12", backend="numpy").evaluate(q).distances)


@pytest.mark.parametrize("content", ["random", "pickled npz", "pickled npy"])
def test_foreign_files_are_refused_without_advice_to_unpickle(tmp_path, content):
    """numpy's own message invites ``allow_pickle=True`` on an untrusted file: never repeat it."""
    from hybrid_collision.approximators.io import load_approximator
    from hybrid_collision.jointspace.dataset import load_dataset

    path = tmp_path / "foreign.npz"
    if content == "random":
        path.write_bytes(np.random.default_rng(0).bytes(4000))
    elif content == "pickled npz":
        with open(path, "wb") as fh:
            np.savez(fh, meta=np.array([{"a": 1}], dtype=object))
    else:
        with open(path, "wb") as fh:
            np.save(fh, np.array([{"a": 1}], dtype=object), allow_pickle=True)
    for load in (hc.load_model, load_approximator, load_dataset):
        with pytest.raises(hc.ModelFileError) as err:
            load(path)
        message = str(err.value)
        assert "foreign.npz" in message and "allow_pickle" not in message and "pickle.load" not in message, message
