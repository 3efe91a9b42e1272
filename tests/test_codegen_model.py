"""Generated C of whole hybrid collision models against the Python model (issue 6).

References are the real Python implementation: ``HybridCollisionModel.evaluate`` (Pinocchio
kinematics + the numpy segment kernel + the approximators' numpy ``predict``/``gradient``) and
``SafetyController.torque``. Models: Solo12 (fitted capsules, 20 pairs) with four learned 2-D
shoulder MLPs trained on a small real joint-space dataset (mirrored by signs); a Solo12 config
whose explicit capsules are collinear, parallel, intersecting and zero-length at chosen
configurations; Talos with its 3-D shoulder pair.
"""

from __future__ import annotations

import ctypes
import json
import re
import tomllib
from importlib import resources

import numpy as np
import pytest

import hybrid_collision as hc
from hybrid_collision.training.calibration import calibrate_offset
from hybrid_collision.approximators.mlp import MLPApproximator
from hybrid_collision.build import assemble_model, build_capsule_model
from hybrid_collision.capsules.segment import TINY_SQ, PARALLEL_SQ, capsule_distance
from hybrid_collision.codegen.build import check_strict
from hybrid_collision.codegen.model_codegen import CompiledCollisionModel, generate_c, load_compiled
from hybrid_collision.config import parse_config
from hybrid_collision.controller import SafetyController
from hybrid_collision.jointspace.dataset import sample_dataset
from hybrid_collision.jointspace.presets import solo12_shoulder, talos_left_shoulder
from hybrid_collision.model import LearnedPair

#: (HAA, HFE) sign flips mapping each leg's shoulder onto FL's (the paper's).
SOLO_SIGNS = {"FL": [1, 1], "FR": [-1, 1], "HL": [1, -1], "HR": [-1, -1]}


def _shoulder_mlp(pair, hidden, seed=0, n_random=600, n_surface=100):
    ds = sample_dataset(pair, n_random, n_surface, seed=seed, progress=False)
    approx = MLPApproximator(hidden, box=ds.meta["box"], periodic=ds.meta["periodic"], max_iter=300, seed=seed)
    approx.fit(ds.q, ds.d)
    calibrate_offset(approx, ds.q[ds.in_collision], margin="none")
    assert approx.offset != 0.0
    return approx


def solo_learned_model(robot, config, hidden=(8,), dims=2):
    """Solo12: the config's 20 fitted capsule pairs + one shoulder MLP trained on FL, mirrored."""
    base = build_capsule_model(config, robot)
    approx = _shoulder_mlp(solo12_shoulder(robot, "FL", dims=dims), hidden)
    learned = []
    for pair in config.joint_space_pairs:
        leg = pair.name.split(":")[1][:2]
        signs = np.array(SOLO_SIGNS[leg] + ([SOLO_SIGNS[leg][1]] if dims == 3 else []), dtype=float)
        learned.append(LearnedPair(pair.name, pair.joints, np.array([robot.joint_index(j) for j in pair.joints]),
                                   signs, approx, config.joint_space_pairs[0].name))
    return assemble_model(config, robot, base.capsules, learned)


@pytest.fixture(scope="module")
def solo_model(solo12, solo12_paper_config):
    return solo_learned_model(solo12, solo12_paper_config)


@pytest.fixture(scope="module")
def solo_lib(solo_model, tmp_path_factory):
    return generate_c(solo_model, tmp_path_factory.mktemp("solo_double"))


@pytest.fixture(scope="module")
def solo_lib_float(solo_model, tmp_path_factory):
    return generate_c(solo_model, tmp_path_factory.mktemp("solo_float"), precision="float")


def _random_configurations(n, seed):
    return np.random.default_rng(seed).uniform(-np.pi, np.pi, (n, 12))


# ----------------------------------------------------------------------------- Solo12 + MLPs


def test_solo12_matches_python_model(solo_model, solo_lib):
    q = _random_configurations(10_000, 0)
    ref = solo_model.evaluate(q)
    out = solo_lib.evaluate(q)
    assert isinstance(out, hc.CollisionResult)
    assert out.pair_names == ref.pair_names and out.units == ref.units
    assert out.units.count("rad") == 4 and out.units.count("m") == 20
    np.testing.assert_allclose(out.distances, ref.distances, rtol=0, atol=1e-10)
    np.testing.assert_allclose(out.jacobians, ref.jacobians, rtol=0, atol=1e-10)
    assert (ref.distances[:, :20] < 0).sum() > 1000  # penetrating capsule pairs
    assert (ref.distances[:, 20:] < 0).sum() > 1000  # shoulders predicted in collision


def test_solo12_torque_matches_safety_controller(solo_model, solo_lib):
    q = _random_configurations(10_000, 1)
    v = np.random.default_rng(2).normal(scale=3.0, size=q.shape)
    ctrl = SafetyController(solo_model)
    parts = ctrl.compute(q, v)
    tau = solo_lib.torque(q, v)
    np.testing.assert_allclose(tau, parts.torque, rtol=0, atol=1e-9)
    saturated = np.abs(parts.unsaturated_torque).max(axis=-1) > solo_model.torque_limit
    assert saturated.sum() > 100 and (~saturated & parts.active.any(axis=-1)).sum() > 100
    np.testing.assert_allclose(np.abs(tau[saturated]).max(axis=-1), solo_model.torque_limit, rtol=1e-12)


def test_floating_base_q_and_batch_shapes(solo_model, solo_lib):
    q = _random_configurations(6, 3).reshape(2, 3, 12)
    full = np.concatenate([np.broadcast_to([0.1, 0.2, 0.3, 0, 0, 0, 1.0], (2, 3, 7)), q], axis=-1)
    out = solo_lib.evaluate(full)
    assert out.distances.shape == (2, 3, 24) and out.jacobians.shape == (2, 3, 24, 12)
    np.testing.assert_array_equal(out.distances, solo_lib.evaluate(q).distances)
    np.testing.assert_allclose(out.distances, solo_model.evaluate(full).distances, rtol=0, atol=1e-10)
    assert solo_lib.torque(q, np.zeros(12)).shape == (2, 3, 12)
    only = solo_lib.evaluate(q[0, 0], jacobians=False)  # distances_only: no Jacobian array at all
    assert only.jacobians is None
    np.testing.assert_array_equal(only.distances, solo_lib.evaluate(q[0, 0]).distances)
    with pytest.raises(hc.InputError, match="shape"):
        solo_lib.evaluate(np.zeros(13))
    with pytest.raises(hc.InputError, match=r"non-finite value \(NaN or inf\) at index \(0,\)"):
        solo_lib.evaluate(np.r_[np.nan, np.zeros(18)])


def test_jacobian_matches_finite_differences(solo_lib):
    q0 = _random_configurations(20, 4)
    h = 1e-6
    eye = h * np.eye(12)
    fd = (solo_lib.evaluate(q0[:, None, :] + eye).distances - solo_lib.evaluate(q0[:, None, :] - eye).distances) / (2 * h)
    jac = solo_lib.evaluate(q0).jacobians
    # fd is (config, joint, pair); random configurations are almost surely away from the kinks
    # of the piecewise-smooth capsule distance
    np.testing.assert_allclose(jac, fd.transpose(0, 2, 1), rtol=0, atol=1e-6)


def test_structural_zeros(solo_model, solo_lib):
    jac = solo_lib.evaluate(_random_configurations(50, 5)).jacobians
    names = solo_model.pair_names
    for k, pair in enumerate(solo_model.learned_pairs):
        others = np.setdiff1d(np.arange(12), pair.indices)
        assert not jac[:, 20 + k, others].any() and np.all(jac[:, 20 + k, pair.indices] != 0)
    # FL upper leg vs FR lower leg: only FL (HAA, HFE) and FR (HAA, HFE, KFE) columns
    k = names.index("FL_UPPER_LEG:FR_LOWER_LEG")
    assert not jac[:, k, [2, 6, 7, 8, 9, 10, 11]].any()


def test_generated_code_has_no_wasted_work(solo_model, solo_lib):
    """One sqrt per capsule pair, one sin and one cos per joint (shared by kinematics and the
    mirrored networks), no division by a constant, no libm tanh."""
    c = solo_lib.code.c_path.read_text()
    body = c[c.index("static void HCi_eval_distances"):]
    body = body[: body.index("\n}\n")]
    assert body.count("HCi_SQRT(") == 20
    assert body.count("HCi_SIN(") == 12 and body.count("HCi_COS(") == 12
    assert body.count("HCi_tanh(") == 4 * 8 and "HCi_TANH(" not in body
    assert not re.search(r"/ \(?[-0-9.]", body)
    spec = solo_lib.code.function("distances")
    assert spec.output_nnz[1] < 24 * 12 / 2  # structurally sparse Jacobian


def test_strict_c89_and_later_standards(solo_lib, solo_lib_float):
    """generate_c compiled both with -std=c89 -pedantic-errors -Wall -Wextra -Werror; the same
    flags pass for C99/C11 (where the float build uses the f functions)."""
    for lib in (solo_lib, solo_lib_float):
        assert "-std=c89" in lib.generation["compile_command"]
        assert "-Werror" in lib.generation["compile_command"]
        check_strict(lib.code.c_path, std="-std=c99")
    h = re.sub(r"\(\s+", "(", re.sub(r",\s+", ", ", solo_lib.code.h_path.read_text()))
    assert "#define SOLO12_PAPER_NQ 12" in h and "#define SOLO12_PAPER_NPAIRS 24" in h
    assert ("int solo12_paper_distances(const solo12_paper_real q[SOLO12_PAPER_NQ], "
            "solo12_paper_real d[SOLO12_PAPER_NPAIRS], solo12_paper_real J[SOLO12_PAPER_NPAIRS * SOLO12_PAPER_NQ])") in h
    assert "int solo12_paper_safety_torque(" in h and "int solo12_paper_distances_batch(" in h
    assert "extern const char *const solo12_paper_joint_names[SOLO12_PAPER_NQ];" in h
    table = (ctypes.c_char_p * 12).in_dll(solo_lib._dll, "solo12_paper_joint_names")
    assert [t.decode() for t in table] == solo_lib.joint_names == hc.load_robot("solo12").joint_names


def test_float_build_within_float_precision(solo_lib, solo_lib_float):
    q = _random_configurations(10_000, 6)
    v = np.random.default_rng(7).normal(size=q.shape)
    ref, out = solo_lib.evaluate(q), solo_lib_float.evaluate(q)
    assert solo_lib_float.dtype == np.float32
    np.testing.assert_allclose(out.distances, ref.distances, rtol=0, atol=2e-6)
    err = np.abs(out.jacobians - ref.jacobians)
    assert np.quantile(err, 0.999) < 1e-5 and err.max() < 1e-3
    tau, tau32 = solo_lib.torque(q, v), solo_lib_float.torque(q, v)
    assert np.quantile(np.abs(tau32 - tau), 0.999) < 1e-4 and np.abs(tau32 - tau).max() < 0.05


def _raw(lib, name, arrays):
    fn = lib.symbol(name)
    fn.restype = ctypes.c_int
    return fn(*[a.ctypes.data_as(ctypes.c_void_p) for a in arrays])


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_input_rejected_outputs_zeroed(solo_lib, bad):
    q = _random_configurations(1, 8)[0]
    d, jac = np.full(24, 7.0), np.full(24 * 12, 7.0)
    assert _raw(solo_lib, "distances", [q, d, jac]) == 0 and np.all(d != 7.0)
    q[5] = bad
    assert _raw(solo_lib, "distances", [q, d, jac]) == 1
    assert not d.any() and not jac.any()
    q[5] = 0.1
    v, tau = np.ones(12), np.full(12, 7.0)
    v[0] = bad
    assert _raw(solo_lib, "safety_torque", [q, v, tau]) == 2 and not tau.any()
    with pytest.raises(hc.InputError, match="v contains a non-finite"):
        solo_lib.torque(q, v)


def test_reload_and_tamper_detection(solo_model, tmp_path):
    lib = generate_c(solo_model, tmp_path / "a")
    again = load_compiled(tmp_path / "a")
    assert isinstance(again, CompiledCollisionModel) and again.library_path == lib.library_path
    q = _random_configurations(10, 9)
    np.testing.assert_array_equal(again.evaluate(q).distances, lib.evaluate(q).distances)
    # the library is gone: rebuilt from the sources, or an error if asked not to compile
    lib.library_path.unlink()
    with pytest.raises(hc.ModelFileError, match="no compiled library"):
        load_compiled(tmp_path / "a", compile_missing=False)
    rebuilt = load_compiled(lib.code.meta_path)
    np.testing.assert_array_equal(rebuilt.evaluate(q).jacobians, lib.evaluate(q).jacobians)
    # edited sources are refused
    c_path = lib.code.c_path
    c_path.write_text(c_path.read_text().replace("0.5", "0.25", 1))
    with pytest.raises(hc.ModelFileError, match="checksum"):
        load_compiled(tmp_path / "a")
    (tmp_path / "empty").mkdir()
    with pytest.raises(hc.ModelFileError, match="no generated C model"):
        load_compiled(tmp_path / "empty")


def test_generate_without_compiling(solo_model, tmp_path):
    code = generate_c(solo_model, tmp_path, compile=False)
    assert code.c_path.is_file() and code.h_path.is_file() and not list(tmp_path.glob("*.so"))
    meta = json.loads(code.meta_path.read_text())
    assert meta["info"]["hybrid_model"]["units"][-1] == "rad"
    lib = load_compiled(tmp_path)  # compiles on first load
    np.testing.assert_allclose(lib.evaluate(np.zeros(12)).distances, solo_model.evaluate(np.zeros(12)).distances,
                               rtol=0, atol=1e-10)


# ----------------------------------------------------------------------------- degenerate capsules

#: Capsules given in the link frames so that, at q = 0 (all link frames axis-aligned), the FL/FR
#: upper-leg segments are collinear and overlapping (parallel + intersecting), the FR lower-leg
#: segment crosses both (skew, intersecting), the HL/HR upper legs are parallel, and the FL/HL
#: lower legs are points (zero length) that coincide.
DEGENERATE_TOML = """
name = "degenerate solo"
[robot]
example_robot_data = "solo12"
[controller]
torque_limit = 2.7
[controller.capsule]
d0 = 0.1
ke = 60.0
kv = 2.0
[capsules.FL_UPPER_LEG]
a = [0.0, 0.0, 0.0]
b = [0.0, -0.15, 0.0]
radius = 0.02
[capsules.FR_UPPER_LEG]
a = [0.0, 0.0, 0.0]
b = [0.0, 0.15, 0.0]
radius = 0.02
[capsules.FR_LOWER_LEG]
a = [0.0, 0.13895, 0.22]
b = [0.0, 0.13895, 0.10]
radius = 0.015
[capsules.HL_UPPER_LEG]
a = [0.0, 0.0, 0.0]
b = [0.0, 0.0, -0.16]
radius = 0.02
[capsules.HR_UPPER_LEG]
a = [0.0, 0.0, 0.0]
b = [0.0, 0.0, -0.16]
radius = 0.02
[capsules.FL_LOWER_LEG]
a = [-0.1946, 0.0, 0.0]
b = [-0.1946, 0.0, 0.0]
radius = 0.02
[capsules.HL_LOWER_LEG]
a = [0.1946, 0.0, 0.0]
b = [0.1946, 0.0, 0.0]
radius = 0.02
[[capsule_pairs]]
a = "FL_UPPER_LEG"
b = "FR_UPPER_LEG"
[[capsule_pairs]]
a = "FL_UPPER_LEG"
b = "FR_LOWER_LEG"
[[capsule_pairs]]
a = "FR_UPPER_LEG"
b = "FR_LOWER_LEG"
[[capsule_pairs]]
a = "HL_UPPER_LEG"
b = "HR_UPPER_LEG"
[[capsule_pairs]]
a = "FL_LOWER_LEG"
b = "HL_LOWER_LEG"
[[capsule_pairs]]
a = "FL_LOWER_LEG"
b = "FR_LOWER_LEG"
[[capsule_pairs]]
a = "HL_LOWER_LEG"
b = "HR_UPPER_LEG"
"""


@pytest.fixture(scope="module")
def degenerate_model(solo12):
    """Assembled without the config's robot checks: FR_UPPER_LEG:FR_LOWER_LEG (the SRDF's Adjacent
    knee, refused in a config) is kept on purpose to exercise the shared-joint columns."""
    from hybrid_collision.capsules.bodies import body_capsules

    config = parse_config(tomllib.loads(DEGENERATE_TOML))
    return assemble_model(config, solo12, body_capsules(solo12, config), [])


@pytest.fixture(scope="module")
def degenerate_lib(degenerate_model, tmp_path_factory):
    return generate_c(degenerate_model, tmp_path_factory.mktemp("degenerate"))


def degenerate_configurations(seed=0):
    """10 000 configurations: random ones, and families on which the designed degeneracies hold
    exactly (joints not involved stay random). Joint order: FL, FR, HL, HR × (HAA, HFE, KFE)."""
    rng = np.random.default_rng(seed)
    parts = [rng.uniform(-np.pi, np.pi, (4000, 12)), rng.uniform(-0.4, 0.4, (1000, 12))]
    fam = rng.uniform(-np.pi, np.pi, (2000, 12))  # FL/FR collinear, FL upper x FR lower crossing
    fam[:, [0, 3, 4, 5]] = 0.0
    parts.append(fam)
    fam = rng.uniform(-np.pi, np.pi, (1000, 12))  # FR upper x FR lower crossing (KFE = 0)
    fam[:, 5] = 0.0
    parts.append(fam)
    fam = rng.uniform(-np.pi, np.pi, (1000, 12))  # HL/HR parallel upper legs
    fam[:, [6, 9]] = 0.0
    fam[:, 10] = fam[:, 7]
    parts.append(fam)
    fam = rng.uniform(-np.pi, np.pi, (1000, 12))  # FL/HL lower-leg points coincide
    fam[:, [0, 1, 2, 6, 7, 8]] = 0.0
    parts.append(fam)
    return np.concatenate(parts)


def _segments(model, q):
    """World segment endpoints of every pair (numpy + Pinocchio), for branch bookkeeping."""
    cm = model.capsule_model
    from hybrid_collision.capsules.kinematics import frames_and_jacobians

    rot, pos, _ = frames_and_jacobians(model.robot.model, model.robot.model.createData(), q, cm.frame_ids, False)
    a = np.einsum("bfij,fj->bfi", rot, cm._a) + pos
    b = np.einsum("bfij,fj->bfi", rot, cm._b) + pos
    return a[:, cm._ia], b[:, cm._ia], a[:, cm._ib], b[:, cm._ib]


def test_degenerate_capsules_match_python_model(degenerate_model, degenerate_lib):
    q = degenerate_configurations()
    assert len(q) == 10_000
    ref = degenerate_model.evaluate(q)
    out = degenerate_lib.evaluate(q)
    np.testing.assert_allclose(out.distances, ref.distances, rtol=0, atol=1e-10)
    np.testing.assert_allclose(out.jacobians, ref.jacobians, rtol=0, atol=1e-10)
    # the degenerate branches of the kernel really were exercised
    a0, a1, b0, b1 = _segments(degenerate_model, q)
    d1, d2 = a1 - a0, b1 - b0
    aa, ee = np.sum(d1 * d1, -1), np.sum(d2 * d2, -1)
    parallel = np.sum(np.cross(d1, d2) ** 2, -1) <= PARALLEL_SQ * aa * ee + 1e-60
    seg = capsule_distance(a0, a1, 0.0, b0, b1, 0.0).segment_distance
    touching = seg <= 1e-15
    assert (parallel & (aa > TINY_SQ) & (ee > TINY_SQ) & ~touching).sum() > 500  # parallel, apart
    assert (parallel & touching & (aa > TINY_SQ) & (ee > TINY_SQ)).sum() > 500  # collinear overlap
    assert (~parallel & touching).sum() > 1000  # skew, crossing
    assert ((aa <= TINY_SQ) & (ee <= TINY_SQ) & touching).sum() > 500  # coincident points
    assert ((aa <= TINY_SQ) & (ee > TINY_SQ)).sum() > 5000  # point vs segment
    assert (ref.distances < 0).sum() > 5000


def test_degenerate_torque_with_damping(degenerate_model, degenerate_lib):
    q = degenerate_configurations(seed=1)
    v = np.random.default_rng(3).normal(size=q.shape)
    parts = SafetyController(degenerate_model).compute(q, v)
    assert np.any(degenerate_model.gains.kv > 0) and parts.active.mean() > 0.3
    np.testing.assert_allclose(degenerate_lib.torque(q, v), parts.torque, rtol=0, atol=1e-9)


def test_common_joints_are_structural_zeros(degenerate_model, degenerate_lib):
    """FR upper vs FR lower leg share FR_HAA and FR_HFE: only the KFE column can move d."""
    k = degenerate_model.pair_names.index("FR_UPPER_LEG:FR_LOWER_LEG")
    jac = degenerate_lib.evaluate(degenerate_configurations()[:3000]).jacobians[:, k]
    assert not np.delete(jac, 5, axis=1).any() and np.any(jac[:, 5] != 0)


# ----------------------------------------------------------------------------- Talos, 3-D shoulder


def talos_model(robot, hidden=(8,)):
    """The built-in Talos config (3 capsule pairs; explicit capsules for the wrist links, whose
    collision geometry is a cylinder) + its 3-D shoulder pair learned on a small real dataset."""
    data = tomllib.loads((resources.files("hybrid_collision") / "robots" / "talos.toml").read_text())
    wrist = {"a": [0.0, 0.0, 0.0], "b": [0.0, 0.0, -0.1], "radius": 0.05}
    data["capsules"] = {"arm_left_7_link": wrist, "arm_right_7_link": wrist}
    config = parse_config(data)
    base = build_capsule_model(config, robot)
    pair_cfg = config.joint_space_pairs[0]
    approx = _shoulder_mlp(talos_left_shoulder(robot), hidden)
    indices = np.array([robot.joint_index(j) for j in pair_cfg.joints])
    learned = [LearnedPair(pair_cfg.name, pair_cfg.joints, indices, np.ones(3), approx, pair_cfg.name)]
    return assemble_model(config, robot, base.capsules, learned)


@pytest.fixture(scope="module")
def talos():
    robot = hc.load_robot("talos")
    return talos_model(robot)


def test_talos_3d_shoulder_matches_python_model(talos, tmp_path):
    lib = generate_c(talos, tmp_path)
    robot = talos.robot
    rng = np.random.default_rng(10)
    q = rng.uniform(robot.lower_limits, robot.upper_limits, (10_000, robot.nq))
    v = rng.normal(size=q.shape)
    ref, out = talos.evaluate(q), lib.evaluate(q)
    assert out.pair_names[-1] == "torso_2_link:arm_left_2_link+arm_left_3_link" and out.units[-1] == "rad"
    np.testing.assert_allclose(out.distances, ref.distances, rtol=0, atol=1e-10)
    np.testing.assert_allclose(out.jacobians, ref.jacobians, rtol=0, atol=1e-10)
    np.testing.assert_allclose(lib.torque(q, v), SafetyController(talos).torque(q, v), rtol=0, atol=1e-9)
    shoulder = talos.learned_pairs[0].indices
    assert not np.delete(out.jacobians[:, -1], shoulder, axis=1).any()
    assert (ref.distances[:, -1] < 0).any() and (ref.distances[:, -1] > 0).any()
    # the arms' capsule pair shares the torso joints: structurally zero there
    torso = [robot.joint_index(j) for j in robot.joint_names if j.startswith("torso")]
    assert torso and not out.jacobians[:, 0, torso].any()


@pytest.mark.slow
def test_solo12_3d_shoulders_48_18(solo12, tmp_path):
    """Solo12 with four 3-D shoulder networks [6,48,18,1] (the paper's largest)."""
    model = solo_learned_model(solo12, hc.load_config("solo12_3d"), hidden=(48, 18), dims=3)
    lib = generate_c(model, tmp_path)
    q = _random_configurations(10_000, 11)
    v = np.random.default_rng(12).normal(size=q.shape)
    ref, out = model.evaluate(q), lib.evaluate(q)
    np.testing.assert_allclose(out.distances, ref.distances, rtol=0, atol=1e-10)
    np.testing.assert_allclose(out.jacobians, ref.jacobians, rtol=0, atol=1e-10)
    np.testing.assert_allclose(lib.torque(q, v), SafetyController(model).torque(q, v), rtol=0, atol=1e-9)


# ----------------------------------------------------------------------------- other approximators


@pytest.mark.parametrize("method", ["svr", "fourier"])
def test_svr_and_fourier_pairs_generate_exactly(solo12, solo12_paper_config, method, tmp_path):
    """Every approximator with to_casadi / gradient_to_casadi is generated (mirrored pairs too)."""
    from hybrid_collision.approximators.fourier import FourierApproximator
    from hybrid_collision.approximators.svr import SVRApproximator

    if method == "svr":
        ds = sample_dataset(solo12_shoulder(solo12, "FL"), 100, 20, seed=1, progress=False)
        approx = SVRApproximator(n_train=60).fit(ds.q, ds.d)
    else:  # fitted on a grid (its contract); any smooth periodic field will do
        g = np.linspace(-np.pi, np.pi, 12, endpoint=False)
        q0, q1 = np.meshgrid(g, g, indexing="ij")
        approx = FourierApproximator(26).fit_grid(np.cos(q0) + 0.4 * np.sin(2 * q1 - q0) - 0.3)
    base = build_capsule_model(solo12_paper_config, solo12)
    learned = []
    for pair in solo12_paper_config.joint_space_pairs:
        leg = pair.name.split(":")[1][:2]
        learned.append(LearnedPair(pair.name, pair.joints, np.array([solo12.joint_index(j) for j in pair.joints]),
                                   np.array(SOLO_SIGNS[leg], dtype=float), approx, solo12_paper_config.joint_space_pairs[0].name))
    model = assemble_model(solo12_paper_config, solo12, base.capsules, learned)
    lib = generate_c(model, tmp_path)
    q = _random_configurations(2000, 13)
    ref, out = model.evaluate(q), lib.evaluate(q)
    np.testing.assert_allclose(out.distances, ref.distances, rtol=0, atol=1e-10)
    np.testing.assert_allclose(out.jacobians, ref.jacobians, rtol=0, atol=1e-10)
