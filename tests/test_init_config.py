"""`hybrid-collision init`: a first collision config found by sampling."""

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


@pytest.fixture(scope="module")
def solo_joint_space(tmp_path_factory):
    """init with a 5 % threshold for every joint count: the base vs lower-leg pairs, whose capsules
    lose 7–13 % of the free samples, are joint-space pairs for sure, as the mirror tests need."""
    path = tmp_path_factory.mktemp("init_js") / "solo12.toml"
    return (init_config("solo12", path, samples=SAMPLES, seed=0, lost_range_threshold=0.05, progress=False),
            load_robot("solo12"))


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


# ---------------------------------------------------------------------------------------------
# mirrors: a joint-space pair reusing an earlier pair's network under sign flips

#: The paper's sign flips of (HAA, HFE, KFE), FL → each leg), not init's own output.
PAPER_SIGNS = {"FL": (1, 1, 1), "FR": (-1, 1, 1), "HL": (1, -1, -1), "HR": (-1, -1, -1)}


def test_solo12_mirrors_reuse_the_fl_networks_under_the_papers_flips(solo_joint_space):
    result, robot = solo_joint_space
    joint = {p["bodies_b"][0]: p for p in result.joint_space_pairs}
    for part, k in (("UPPER_LEG", 2), ("LOWER_LEG", 3)):
        assert "mirror_of" not in joint[f"FL_{part}"]
        for leg in ("FR", "HL", "HR"):
            pair = joint[f"{leg}_{part}"]
            assert pair["mirror_of"] == f"base_link:FL_{part}", (leg, part)
            assert tuple(pair["mirror_signs"]) == PAPER_SIGNS[leg][:k], (leg, part)
            assert pair["joints"] == [f"{leg}_{j}" for j in ("HAA", "HFE", "KFE")[:k]]
            assert "Mirror of base_link:FL_" in pair["reason"]
    config = load_config(result.path)
    validate_against_robot(config, robot)
    trained = [p.name for p in config.joint_space_pairs if p.mirror_of is None]
    assert trained == ["base_link:FL_UPPER_LEG", "base_link:FL_LOWER_LEG"]
    # a network serving four legs is trained from several initialisations, a mirror trains none
    for pair in config.joint_space_pairs:
        restarts = pair.approximator.options.get("n_restarts", 1)
        assert (restarts >= 2) == (pair.mirror_of is None), pair.name
        assert pair.mirror_of is not None or pair.approximator.options.get("recipe") == (
            "notch" if len(pair.joints) == 2 else "wide-band"), pair.name
    mirrored = config.joint_space_pair("base_link:HR_LOWER_LEG")
    assert mirrored.mirror_of == "base_link:FL_LOWER_LEG" and mirrored.mirror_signs == (-1.0, -1.0, -1.0)
    # the evidence, checked here on the meshes: labels of HR at q and of FL at s·q agree
    fl, hr = _Checker(robot, [("base_link", "FL_LOWER_LEG")]), _Checker(robot, [("base_link", "HR_LOWER_LEG")])
    q = result.q[:300]
    flipped = q.copy()
    flipped[:, [robot.joint_index(f"FL_{j}") for j in ("HAA", "HFE", "KFE")]] = \
        -q[:, [robot.joint_index(f"HR_{j}") for j in ("HAA", "HFE", "KFE")]]
    assert np.mean(fl(flipped)[:, 0] == hr(q)[:, 0]) >= 0.99


def test_structural_twins_that_are_not_mirrors_are_rejected():
    """UR5's base:upper_arm (pan, lift) and forearm:wrist_2 (wrist 1, 2) have the same structure
    (two revolute joints on one side, boxes one full turn) and similar collision shares, but their
    meshes have nothing in common: no sign flip makes their labels agree, so no mirror."""
    result = init_config("ur5", None, samples=SAMPLES, seed=0, progress=False)
    robot = load_robot("ur5")
    pairs = {(p["bodies_a"][0], p["bodies_b"][0]): p for p in result.joint_space_pairs}
    one, two = pairs[("base_link", "upper_arm_link")], pairs[("forearm_link", "wrist_2_link")]
    assert len(one["joints"]) == len(two["joints"]) == 2 and one["box"] == two["box"]
    assert not any("mirror_of" in p for p in result.joint_space_pairs)
    labels_two = _Checker(robot, [("forearm_link", "wrist_2_link")])(result.q)[:, 0]
    check_one = _Checker(robot, [("base_link", "upper_arm_link")])
    assert labels_two.sum() >= 20  # enough collisions to be compared at all
    idx_one = [robot.joint_index(j) for j in one["joints"]]
    idx_two = [robot.joint_index(j) for j in two["joints"]]
    for signs in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
        q = result.q.copy()
        q[:, idx_one] = np.array(signs) * result.q[:, idx_two]
        labels_one = check_one(q)[:, 0]
        assert np.sum(labels_one != labels_two) > 0.5 * np.sum(labels_one | labels_two), signs


def test_labels_that_do_not_agree_are_rejected(solo_joint_space, monkeypatch):
    """The decision rests on the labels, not on the collision share: FR's lower-leg labels taken at
    other configurations (same share) are no mirror of FL's; nor are FR's own labels with three
    of them made wrong far from contact (within the 10 % budget, but the surfaces differ there)."""
    import coal

    from hybrid_collision.init_config import _bodies, _find_mirrors, _sampling_ranges

    result, robot = solo_joint_space
    legs = ("FL_LOWER_LEG", "FR_LOWER_LEG")
    pairs = [dict(p, joints=[f"{p['bodies_b'][0][:2]}_{j}" for j in ("HAA", "HFE", "KFE")])
             for p in result.joint_space_pairs if p["bodies_b"][0] in legs]
    bodies = _bodies(robot)
    index = {b.name: i for i, b in enumerate(bodies)}
    candidates = [(index["base_link"], index[leg]) for leg in legs]
    mesh = np.stack([result.mesh_collision[f"base_link:{leg}"] for leg in legs], axis=1)
    ranges = _sampling_ranges(robot)
    found = _find_mirrors(robot, bodies, candidates, pairs, result.q, mesh, ranges)
    assert set(found) == {1} and found[1].signs == PAPER_SIGNS["FR"]
    shuffled = mesh.copy()
    shuffled[:, 1] = np.random.default_rng(0).permutation(mesh[:, 1])
    assert _find_mirrors(robot, bodies, candidates, pairs, result.q, shuffled, ranges) == {}

    data, geom = robot.model.createData(), robot.collision_model
    gdata = pin.GeometryData(geom)
    objects = geom.geometryObjects

    def clearance(s):  # exact mesh distance of base_link and FR_LOWER_LEG at sample s
        pin.updateGeometryPlacements(robot.model, data, geom, gdata, result.q[s])
        tf = [coal.Transform3s(m.rotation, m.translation) for m in gdata.oMg]
        return min(coal.distance(objects[a].geometry, tf[a], objects[b].geometry, tf[b], coal.DistanceRequest(),
                                 coal.DistanceResult())
                   for a in robot.body_geometry_ids("base_link") for b in robot.body_geometry_ids("FR_LOWER_LEG"))

    far = np.flatnonzero(~mesh[:, 1])[:3]
    assert min(clearance(s) for s in far) > 0.01  # ≥ 1 cm from contact: no mesh asymmetry explains them
    wrong = mesh.copy()
    wrong[far, 1] = True
    assert len(far) < 0.1 * np.sum(wrong[:, 0] | wrong[:, 1])
    assert _find_mirrors(robot, bodies, candidates, pairs, result.q, wrong, ranges) == {}
    # ... and it is the clearance test that rejects them: without it they would pass
    import importlib

    init_module = importlib.import_module("hybrid_collision.init_config")  # the module, not the function
    monkeypatch.setattr(init_module, "MIRROR_CLEARANCE", 1.0)
    assert set(_find_mirrors(robot, bodies, candidates, pairs, result.q, wrong, ranges)) == {1}


def test_joints_are_matched_by_the_tree_not_by_names():
    """The path between two bodies, seen from either body, maps joint by joint onto its twin's."""
    from hybrid_collision.init_config import _correspondences, _path_sides

    robot = load_robot("solo12")
    model = robot.model
    jid = model.getJointId
    base, fl, fr = 0, jid("FL_HFE"), jid("FR_HFE")
    expected = {jid("FL_HAA"): jid("FR_HAA"), jid("FL_HFE"): jid("FR_HFE")}
    assert _correspondences(model, _path_sides(model, base, fl), _path_sides(model, base, fr)) == [expected]
    assert _correspondences(model, _path_sides(model, base, fl), _path_sides(model, fr, base)) == [expected]
    # a path of another shape (one joint on each side of the base) matches nothing
    assert _correspondences(model, _path_sides(model, base, fl),
                            _path_sides(model, jid("FL_HAA"), jid("FR_HAA"))) == []


# ----------------------------------------------------------------------------------------------
# several capsules per body; rare contacts


def _modelled(result) -> set:
    return ({_key(p["a"], p["b"]) for p in result.capsule_pairs}
            | {_key(p["bodies_a"][0], p["bodies_b"][0]) for p in result.joint_space_pairs})


def _uniform(robot, n: int, seed: int) -> np.ndarray:
    lo, hi = np.asarray(robot.lower_limits, dtype=float), np.asarray(robot.upper_limits, dtype=float)
    assert np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))
    return lo + (hi - lo) * np.random.default_rng(seed).random((n, robot.nq))


@pytest.fixture(scope="module")
def panda(tmp_path_factory):
    path = tmp_path_factory.mktemp("init_panda") / "panda.toml"
    return init_config("panda", path, samples=SAMPLES, seed=0, progress=False), load_robot("panda")


def test_bodies_with_several_capsules_are_written_built_and_cover_their_collisions(panda):
    """Panda's link6 and link7 (with the hand) waste room in one capsule: init writes their
    ``count`` (link6: 2), build fits that many and gives a pair k_A·k_B rows; wherever coal finds
    the meshes of such a pair colliding, one of its rows reads ≤ 0."""
    import dataclasses

    from hybrid_collision.build import build_model

    result, robot = panda
    counts = {body: item["count"] for body, item in result.capsule_counts.items()}
    assert counts.get("panda_link6") == 2 and counts.get("panda_link7", 1) >= 2, counts
    for body, k in counts.items():
        assert f'[capsules."{body}"]\ncount = {k}' in result.text
    config = load_config(result.path)
    assert {body: spec.count for body, spec in config.capsules.items()} == counts
    # the capsule rows only (the learned pair is not what this test is about, and slow to train)
    model = build_model(dataclasses.replace(config, joint_space_pairs=()), progress=False)
    several = [(p.body_a, p.body_b) for p in config.capsule_pairs if {p.body_a, p.body_b} & set(counts)]
    rows = {pair: [r for r, row in enumerate(model.capsule_pairs) if (row.body_a, row.body_b) == pair]
            for pair in several}
    for (a, b), idx in rows.items():
        assert len(idx) == counts.get(a, 1) * counts.get(b, 1), (a, b)
        if counts.get(a, 1) == 2:
            assert {model.pair_names[r].split(":")[0] for r in idx} == {f"{a}#0", f"{a}#1"}
    q = _uniform(robot, 1500, seed=3)
    labels = _Checker(robot, several)(q)
    assert labels.any(axis=0).sum() >= 3, "few collisions of these pairs: the test would check little"
    distances = np.atleast_2d(model.evaluate(q, jacobians=False).distances)
    for k, pair in enumerate(several):
        read = distances[:, rows[pair]].min(axis=1) <= 0
        assert not (labels[:, k] & ~read).any(), pair


def test_a_pair_moved_by_one_joint_gets_the_exact_interval_distance(panda):
    """Panda's fingers: the right one mimics the left, so one coordinate of q moves them relative to
    each other; their capsules lose range, so init makes them a joint-space pair of that one joint
    with the exact interval method, and build takes it as written."""
    result, robot = panda
    fingers = [p for p in result.joint_space_pairs
               if {p["bodies_a"][0], p["bodies_b"][0]} == {"panda_leftfinger", "panda_rightfinger"}]
    assert len(fingers) == 1 and fingers[0]["joints"] == ["panda_finger_joint1"], result.joint_space_pairs
    assert 'approximator = { method = "interval" }' in result.text
    config = load_config(result.path)
    pair = next(p for p in config.joint_space_pairs if p.joints == ("panda_finger_joint1",))
    assert pair.approximator.method == "interval"
    # metres of finger travel (a 4 cm range): a d0 of the revolute pairs' 0.2 would always push
    assert pair.gains.d0 == pytest.approx(0.01)
    assert not any({p.body_a, p.body_b} == {"panda_leftfinger", "panda_rightfinger"} for p in config.capsule_pairs)


def test_the_local_search_finds_contacts_rarer_than_the_samples():
    """With few samples (300), pairs that collide in independent configurations but in none of init's
    samples (evidence: coal on both sets) are still found, each with a configuration where coal
    confirms the collision; without the local search they are left out."""
    robot = load_robot("panda")
    result = init_config("panda", None, samples=300, seed=0, progress=False)
    plain = init_config("panda", None, samples=300, seed=0, progress=False, local_search=False)
    pairs = [tuple(name.split(":")) for name in result.mesh_collision]
    checker = _Checker(robot, pairs)
    own = checker(result.q).any(axis=0)
    elsewhere = checker(_uniform(robot, 3000, seed=7)).any(axis=0)
    rare = [pairs[k] for k in np.flatnonzero(elsewhere & ~own)]
    assert len(rare) >= 3, rare
    assert not {_key(*p) for p in rare} & _modelled(plain)
    missing = {_key(*p) for p in rare} - _modelled(result)
    assert not missing, sorted(missing)
    for entry in result.capsule_pairs + result.joint_space_pairs:
        if "collision_q" in entry:
            a, b = (entry["a"], entry["b"]) if "a" in entry else (entry["bodies_a"][0], entry["bodies_b"][0])
            assert _Checker(robot, [(a, b)])(np.array(entry["collision_q"]))[0, 0], (a, b)


@pytest.mark.slow
def test_g1_rare_contact_of_a_hip_and_the_other_elbow_is_modelled():
    """G1's right hip pitch link meets the left elbow in 1 of 3000 random configurations (seed 1,
    coal); in none of init's 3000 samples (seed 0): the local search must still find it."""
    pair = ("right_hip_pitch_link", "left_elbow_link")
    robot = load_robot("g1")
    result = init_config("g1", None, seed=0, progress=False)
    checker = _Checker(robot, [pair])
    from hybrid_collision.init_config import _sampling_ranges

    ranges = _sampling_ranges(robot)
    q = ranges[:, 0] + (ranges[:, 1] - ranges[:, 0]) * np.random.default_rng(1).random((3000, robot.nq))
    assert checker(q).any() and not checker(result.q).any()
    assert _key(*pair) in _modelled(result)


@pytest.mark.parametrize("kwargs, culprit", [
    ({"max_capsules": 0}, "max_capsules"), ({"max_capsules": 2.5}, "max_capsules"),
    ({"min_saving": 0}, "min_saving"), ({"min_saving": True}, "min_saving")])
def test_bad_capsule_options_are_refused_by_name(kwargs, culprit):
    from hybrid_collision.errors import InputError

    with pytest.raises(InputError, match=culprit):
        init_config("panda", None, samples=10, progress=False, **kwargs)


def test_the_split_follows_the_thresholds_by_joint_count(solo):
    """A pair over 1–2 joints is learned once its capsules lose ≥ 3 % of the free samples (its
    network loses less), over 3 joints ≥ 5 %; mirrored twins follow their pair; the file says so."""
    from hybrid_collision.errors import InputError
    from hybrid_collision.init_config import LOST_RANGE_THRESHOLDS

    result, _ = solo
    assert LOST_RANGE_THRESHOLDS == {1: 0.03, 2: 0.03, 3: 0.05}
    for pair in result.capsule_pairs:
        k = len(pair["path_joints"])
        if 1 <= k <= 3:
            assert pair["capsule_lost_pct"] < 100 * LOST_RANGE_THRESHOLDS[k], pair
    for pair in result.joint_space_pairs:
        limit = 100 * LOST_RANGE_THRESHOLDS[len(pair["joints"])]
        assert pair["capsule_lost_pct"] >= limit or "twins are split alike" in pair["reason"], pair
    assert "≥ 3 % (1-2 joints), 5 % (3 joints) of the sampled configurations" in " ".join(
        line.lstrip("# ") for line in result.text.splitlines())
    for bad in (1.5, -0.1, "a lot", True):
        with pytest.raises(InputError, match="lost_range_threshold must be a share in"):
            init_config("solo12", None, samples=10, lost_range_threshold=bad)
