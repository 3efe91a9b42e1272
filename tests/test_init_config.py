"""`hybrid-collision init`: a first collision config found by sampling (DESIGN §11)."""

import io
import json
import tomllib
from contextlib import redirect_stdout
from importlib import resources

import numpy as np
import pinocchio as pin
import pytest

from hybrid_collision.cli import main
from hybrid_collision.config import load_config, validate_against_robot
from hybrid_collision.init_config import init_config
from hybrid_collision.robot import load_robot

SAMPLES = 1000
LEGS = ("FL", "FR", "HL", "HR")


def _key(a, b):
    return tuple(sorted((a, b)))


def _paper_capsule_pairs():
    data = tomllib.loads((resources.files("hybrid_collision") / "robots" / "solo12.toml").read_text())
    return {_key(p["a"], p["b"]) for p in data["capsule_pairs"]}


@pytest.fixture(scope="module")
def solo(tmp_path_factory):
    path = tmp_path_factory.mktemp("init") / "solo12.toml"
    return init_config("solo12", path, samples=SAMPLES, seed=0, progress=False), load_robot("solo12")


class _Checker:
    """Exact mesh collision of body pairs, built here with Pinocchio's own collision routine
    (independent of the code under test): every geometry on one joint against every one on the other."""

    def __init__(self, robot, pairs):
        self.robot = robot
        source = robot.collision_model
        self.geom = pin.GeometryModel()
        self.owner = []
        local = {}
        for k, (a, b) in enumerate(pairs):
            ga = [i for i, g in enumerate(source.geometryObjects) if g.parentJoint == robot.body_joint(a)]
            gb = [i for i, g in enumerate(source.geometryObjects) if g.parentJoint == robot.body_joint(b)]
            assert ga and gb
            for i in ga + gb:
                if i not in local:
                    local[i] = self.geom.addGeometryObject(source.geometryObjects[i])
            for i in ga:
                for j in gb:
                    self.geom.addCollisionPair(pin.CollisionPair(local[i], local[j]))
                    self.owner.append(k)
        self.owner = np.array(self.owner)
        self.n = len(pairs)
        self.data = robot.model.createData()
        self.geom_data = pin.GeometryData(self.geom)

    def __call__(self, q) -> np.ndarray:
        """(N, n) → (N, pairs) bool."""
        q = np.atleast_2d(q)
        out = np.zeros((len(q), self.n), dtype=bool)
        for s, qs in enumerate(q):
            pin.computeCollisions(self.robot.model, self.data, self.geom, self.geom_data, qs, False)
            hits = np.array([r.isCollision() for r in self.geom_data.collisionResults], dtype=bool)
            np.logical_or.at(out[s], self.owner, hits)
        return out


def test_solo12_finds_the_paper_pairs_and_splits_them_as_the_paper(solo):
    result, _ = solo
    capsules = {_key(p["a"], p["b"]) for p in result.capsule_pairs}
    assert _paper_capsule_pairs() <= capsules, sorted(_paper_capsule_pairs() - capsules)
    joint = {_key(p["bodies_a"][0], p["bodies_b"][0]): p for p in result.joint_space_pairs}
    for leg in LEGS:
        pair = joint[_key("base_link", f"{leg}_UPPER_LEG")]
        assert pair["joints"] == [f"{leg}_HAA", f"{leg}_HFE"]
        assert "joint-space pair" in pair["reason"] and "capsules collide in" in pair["reason"]
    # no leg-leg pair became a joint-space pair; every entry has exactly one body per side
    assert not {k for k in joint if "base_link" not in k}
    assert all(len(p["bodies_a"]) == len(p["bodies_b"]) == 1 for p in result.joint_space_pairs)
    assert not capsules & set(joint)


def test_solo12_extra_pairs_really_collide_and_skipped_ones_did_not(solo):
    result, robot = solo
    paper = _paper_capsule_pairs() | {_key("base_link", f"{leg}_UPPER_LEG") for leg in LEGS}
    found = [(p["a"], p["b"], p) for p in result.capsule_pairs]
    found += [(p["bodies_a"][0], p["bodies_b"][0], p) for p in result.joint_space_pairs]
    extras = [(a, b, p) for a, b, p in found if _key(a, b) not in paper]
    assert extras, "expected more collidable pairs than the paper's (e.g. base_link vs lower legs)"
    assert {_key("base_link", f"{leg}_LOWER_LEG") for leg in LEGS} <= {_key(a, b) for a, b, _ in extras}
    checker = _Checker(robot, [(a, b) for a, b, _ in extras])
    labels = checker(result.q)
    for k, (a, b, p) in enumerate(extras):
        if "collision_q" in p:  # found by the local search
            assert checker(np.array(p["collision_q"]))[0, k], (a, b)
        else:
            assert labels[:, k].any(), (a, b)
            assert labels[:, k].mean() == pytest.approx(p["mesh_collision_pct"] / 100, abs=1e-12), (a, b)
    never = [(s["a"], s["b"]) for s in result.skipped if s["reason"].startswith("never collided")]
    assert never
    labels = _Checker(robot, never)(result.q)
    assert not labels.any(), [never[k] for k in np.flatnonzero(labels.any(axis=0))]
    reasons = {s["reason"].split(" ")[0] for s in result.skipped}
    assert {"never", "parent", "same"} <= reasons
    skipped = {_key(s["a"], s["b"]) for s in result.skipped}
    assert _key("base_link", "FL_SHOULDER") in skipped and _key("FL_LOWER_LEG", "FL_FOOT") in skipped
    assert not skipped & {_key(a, b) for a, b, _ in found}


def test_solo12_file_loads_and_names_real_bodies(solo):
    result, robot = solo
    config = load_config(result.path)
    validate_against_robot(config, robot)
    assert len(config.capsule_pairs) == len(result.capsule_pairs)
    assert len(config.joint_space_pairs) == len(result.joint_space_pairs)
    assert "base_link:FL_UPPER_LEG" in config.pair_names
    pair = config.joint_space_pair("base_link:FL_UPPER_LEG")
    assert pair.box == ((-np.pi, np.pi), (-np.pi, np.pi))  # limits ±10 rad: one full turn
    assert pair.n_random <= 20000 and pair.grid <= 200
    text = open(result.path).read()
    assert text.count("# capsule pair:") == len(result.capsule_pairs)
    assert text.count("# joint-space pair:") == len(result.joint_space_pairs)
    assert "never collided" in text  # the skipped pairs, as comments


def test_cli_json_keys_and_errors(tmp_path):
    out = tmp_path / "solo.toml"
    buf = io.StringIO()
    with redirect_stdout(buf):
        code = main(["init", "solo12", "-o", str(out), "--json", "--samples", "200", "--seed", "1"])
    assert code == 0
    data = json.loads(buf.getvalue())
    assert {"path", "capsule_pairs", "joint_space_pairs", "skipped"} <= data.keys()
    assert data["path"] == str(out) and out.is_file()
    assert all({"a", "b", "reason"} <= p.keys() for p in data["capsule_pairs"] + data["skipped"])
    assert all({"bodies_a", "bodies_b", "joints", "reason"} <= p.keys() for p in data["joint_space_pairs"])
    load_config(out)
    for argv, culprit in ((["init", "solo12", "-o", str(out), "--samples", "0"], "--samples"),
                          (["init", "no_such_robot", "-o", str(out)], "no_such_robot"),
                          (["init", "solo12", "-o", str(tmp_path)], "folder"),
                          (["init", str(tmp_path / "missing.urdf"), "-o", str(out)], "missing.urdf")):
        buf = io.StringIO()
        with redirect_stdout(buf):
            assert main(argv + ["--json"]) == 2, argv
        assert culprit in json.loads(buf.getvalue())["error"], argv


def test_second_robot_runs_and_loads(tmp_path):
    path = tmp_path / "ur5.toml"
    result = init_config("ur5", path, samples=SAMPLES, seed=0, progress=False)
    config = load_config(path)
    robot = load_robot("ur5")
    validate_against_robot(config, robot)
    assert result.capsule_pairs and config.pair_names
    # parent and child never become pairs; every joint-space pair has 2-3 joints within the limits
    assert {_key("base_link", "shoulder_link"), _key("upper_arm_link", "forearm_link")} <= {
        _key(s["a"], s["b"]) for s in result.skipped}
    for pair in config.joint_space_pairs:
        assert 2 <= len(pair.joints) <= 3
        for joint, (lo, hi) in zip(pair.joints, pair.box):
            i = robot.joint_index(joint)
            assert robot.lower_limits[i] - 1e-12 <= lo < hi <= robot.upper_limits[i] + 1e-12


def test_urdf_path_with_out_of_range_rest(tmp_path):
    """A URDF path works; joints whose 0 lies outside the limits get a q_rest inside them (panda)."""
    import example_robot_data as erd

    loader = erd.robots_loader.loader("panda")
    path = tmp_path / "panda.toml"
    result = init_config(loader.df_path, path, srdf=loader.srdf_path, samples=400, seed=0, progress=False,
                         package_dirs=[str(__import__("pathlib").Path(loader.model_path).parent.parent)])
    config = load_config(path)
    validate_against_robot(config, config.robot.load())
    assert config.robot.urdf is not None and config.robot.srdf is not None
    robot = config.robot.load()
    for pair in config.joint_space_pairs:
        for joint, value in pair.q_rest.items():
            i = robot.joint_index(joint)
            assert robot.lower_limits[i] <= value <= robot.upper_limits[i]
    assert result.capsule_pairs or result.joint_space_pairs


@pytest.mark.slow
def test_build_takes_the_solo12_file(solo, tmp_path):
    result, _ = solo
    out = tmp_path / "model.npz"
    assert main(["build", result.path, "-o", str(out), "--jobs", "2"]) == 0
    from hybrid_collision.model import load_model

    model = load_model(str(out), backend="numpy")
    assert set(model.pair_names) == set(load_config(result.path).pair_names)
