"""Generated C (compiled with the strict C89 flags) against CasADi and against Pinocchio + numpy.

The stand-in model: "distances" between the four Solo12 feet (sphere radius r), their analytic
Jacobians from the symbolic frame Jacobians, and a safety torque tau = Jᵀ f with
f = ke (d0 − d) − kv J v where d < d0 (eq. 9–10).
"""

import ctypes
import itertools
import re

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

import hybrid_collision as hc
from hybrid_collision.codegen.build import check_strict
from hybrid_collision.codegen.emit import GeneratedCode, emit_c
from hybrid_collision.codegen.generate import generate_c
from hybrid_collision.codegen.kinematics import SymbolicKinematics
from hybrid_collision.codegen.loader import CompiledModel

FEET = ["FL_FOOT", "FR_FOOT", "HL_FOOT", "HR_FOOT"]
PAIRS = list(itertools.combinations(range(4), 2))
NAMES = [f"{FEET[a]}:{FEET[b]}" for a, b in PAIRS]
D0, KE, KV = 0.35, 60.0, 0.5


def feet_functions(model, radius=0.02, kv=KV):
    kin = SymbolicKinematics(model)
    pos = [kin.frame_placement(f)[1] for f in FEET]
    jac = [kin.frame_jacobian_world_aligned(f)[0:3, :] for f in FEET]
    d, rows = [], []
    for a, b in PAIRS:
        diff = pos[a] - pos[b]
        norm = ca.norm_2(diff)
        d.append(norm - 2 * radius)
        rows.append(ca.mtimes((diff / norm).T, jac[a] - jac[b]))
    d, J = ca.vertcat(*d), ca.vertcat(*rows)
    v = ca.SX.sym("v", model.nv)
    force = ca.if_else(d < D0, KE * (D0 - d) - kv * ca.mtimes(J, v), 0)
    tau = ca.mtimes(J.T, force)
    return {
        "distances": ca.Function("distances", [kin.q], [d, J], ["q"], ["d", "J"]),
        "safety_torque": ca.Function("safety_torque", [kin.q, v], [tau], ["q", "v"], ["tau"]),
    }


def reference(model, q, v, radius=0.02, kv=KV):
    """Independent numpy + Pinocchio evaluation of the stand-in model."""
    data = model.createData()
    ids = [model.getFrameId(f) for f in FEET]
    ds, js, taus = [], [], []
    for qi, vi in zip(q, v):
        pin.computeJointJacobians(model, data, qi)
        pin.updateFramePlacements(model, data)
        pos = [data.oMf[i].translation for i in ids]
        jac = [pin.getFrameJacobian(model, data, i, pin.LOCAL_WORLD_ALIGNED)[:3] for i in ids]
        d = np.array([np.linalg.norm(pos[a] - pos[b]) - 2 * radius for a, b in PAIRS])
        J = np.array([(pos[a] - pos[b]) @ (jac[a] - jac[b]) / np.linalg.norm(pos[a] - pos[b]) for a, b in PAIRS])
        f = np.where(d < D0, KE * (D0 - d) - kv * (J @ vi), 0.0)
        ds.append(d), js.append(J), taus.append(J.T @ f)
    return np.array(ds), np.array(js), np.array(taus)


@pytest.fixture(scope="module")
def feet(solo12):
    return feet_functions(solo12.model)


@pytest.fixture(scope="module")
def built(feet, tmp_path_factory):
    out = tmp_path_factory.mktemp("c_double")
    return generate_c("solo12 feet", feet, NAMES, 12, out, "double")


@pytest.fixture(scope="module")
def built_float(feet, tmp_path_factory):
    out = tmp_path_factory.mktemp("c_float")
    return generate_c("solo12 feet", feet, NAMES, 12, out, "float")


def test_compiled_matches_casadi_and_pinocchio(built, feet, solo12):
    rng = np.random.default_rng(0)
    n = 4000
    q = rng.uniform(-np.pi, np.pi, (n, 12))
    v = rng.normal(size=(n, 12))
    d, J = built.evaluate(q)
    tau = built.torque(q, v)
    assert d.shape == (n, 6) and J.shape == (n, 6, 12) and tau.shape == (n, 12)
    # CasADi's own evaluation of the same functions
    ref_d, ref_j = (np.array(x) for x in feet["distances"].map(n)(q.T))
    np.testing.assert_allclose(d, ref_d.T, rtol=0, atol=1e-12)
    np.testing.assert_allclose(J, ref_j.reshape(6, n, 12).transpose(1, 0, 2), rtol=0, atol=1e-12)
    ref_tau = np.array(feet["safety_torque"].map(n)(q.T, v.T)).T
    np.testing.assert_allclose(tau, ref_tau, rtol=0, atol=1e-12)
    # independent reference (a subset: Pinocchio per configuration is slower)
    pd, pj, ptau = reference(solo12.model, q[:300], v[:300])
    np.testing.assert_allclose(d[:300], pd, rtol=0, atol=1e-12)
    np.testing.assert_allclose(J[:300], pj, rtol=0, atol=1e-12)
    np.testing.assert_allclose(tau[:300], ptau, rtol=0, atol=1e-10)
    assert np.any(d < D0, axis=1).mean() > 0.1  # the torque branch is exercised


def test_jacobian_matches_finite_differences(built):
    q = np.random.default_rng(1).uniform(-2, 2, 12)
    h = 1e-6
    steps = q + h * np.eye(12)
    back = q - h * np.eye(12)
    fd = ((built.evaluate(steps).distances - built.evaluate(back).distances) / (2 * h)).T
    np.testing.assert_allclose(built.evaluate(q).jacobians, fd, atol=1e-7)


def test_batch_shapes_broadcast(built):
    q = np.random.default_rng(2).uniform(-1, 1, (3, 4, 12))
    d, J = built.evaluate(q)
    assert d.shape == (3, 4, 6) and J.shape == (3, 4, 6, 12)
    d1, J1 = built.evaluate(q[1, 2])
    np.testing.assert_array_equal(d[1, 2], d1)
    np.testing.assert_array_equal(J[1, 2], J1)
    tau = built.torque(q, np.zeros(12))  # v broadcast against q
    assert tau.shape == (3, 4, 12)


def test_float_build(built_float, built):
    assert built_float.dtype == np.float32
    q = np.random.default_rng(3).uniform(-np.pi, np.pi, (2000, 12))
    v = np.random.default_rng(4).normal(size=(2000, 12))
    d, J = built.evaluate(q)
    d32, J32 = built_float.evaluate(q)
    np.testing.assert_allclose(d32, d, rtol=0, atol=2e-6)
    np.testing.assert_allclose(J32, J, rtol=0, atol=2e-5)
    np.testing.assert_allclose(built_float.torque(q, v), built.torque(q, v), rtol=0, atol=2e-3)
    with pytest.raises(hc.InputError, match="float build"):
        built_float.evaluate(np.full(12, 1e39))  # finite in double, inf in float
    header = built_float.code.h_path.read_text()
    assert "typedef float solo12_feet_real;" in header and "SOLO12_FEET_REAL_IS_FLOAT 1" in header


@pytest.mark.parametrize("std", ["-std=c89", "-std=c99", "-std=c11"])
def test_strict_flags_for_every_standard(built, built_float, std):
    """The library build already enforced -std=c89 -pedantic-errors -Wall -Wextra -Werror;
    the float build also uses the C99 float functions when compiled as C99."""
    check_strict(built.code.c_path, std=std)
    check_strict(built_float.code.c_path, std=std)


def test_header_api(built):
    h = built.code.h_path.read_text()
    for text in [
        "#define SOLO12_FEET_NQ 12",
        "#define SOLO12_FEET_NPAIRS 6",
        "extern const char *const solo12_feet_pair_names[SOLO12_FEET_NPAIRS];",
        "typedef double solo12_feet_real;",
        "solo12_feet_real J[SOLO12_FEET_NPAIRS * SOLO12_FEET_NQ]",
        "int solo12_feet_safety_torque(",
        "int solo12_feet_distances_batch(",
    ]:
        assert text in h, text
    c = built.code.c_path.read_text()
    assert "casadi" not in c.lower() and "malloc" not in c and "//" not in c.replace("://", "")
    # only const tables at file scope: every global definition is const or a function
    globals_ = [ln for ln in c.splitlines() if ln and not ln[0].isspace() and "=" in ln and "(" not in ln]
    assert globals_ and all(ln.startswith("const ") for ln in globals_), globals_
    assert built.pair_names == tuple(NAMES)


def _raw_call(lib, name, arrays):
    fn = lib.symbol(name)
    fn.restype = ctypes.c_int
    return fn(*[a.ctypes.data_as(ctypes.c_void_p) for a in arrays])


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_input_returns_code_and_zeroes_outputs(built, bad):
    q = np.random.default_rng(5).uniform(-1, 1, 12)
    d, J = np.full(6, 7.0), np.full(72, 7.0)
    assert _raw_call(built, "distances", [q, d, J]) == 0
    assert np.all(d != 7.0)
    q[4] = bad
    d[:], J[:] = 7.0, 7.0
    assert _raw_call(built, "distances", [q, d, J]) == 1
    assert not d.any() and not J.any()
    q[4] = 0.3
    v, tau = np.zeros(12), np.full(12, 7.0)
    v[11] = bad
    assert _raw_call(built, "safety_torque", [q, v, tau]) == 2
    assert not tau.any()
    with pytest.raises(hc.InputError, match="non-finite"):
        built.evaluate(np.where(np.arange(12) == 4, bad, 0.0))


def test_batch_counts_rejected_configurations(built):
    q = np.random.default_rng(6).uniform(-1, 1, (10, 12))
    q[[2, 7], 3] = np.nan
    (d, J), bad = built.call("distances", q, check=False)
    assert bad == 2
    assert not d[[2, 7]].any() and not J[[2, 7]].any()
    good = [0, 1, 3, 4, 5, 6, 8, 9]
    ref_d, ref_j = built.evaluate(q[good])
    np.testing.assert_array_equal(d[good], ref_d)
    np.testing.assert_array_equal(J[good], ref_j)


def test_outputs_may_alias_inputs(built):
    rng = np.random.default_rng(7)
    q, v = rng.uniform(-1, 1, 12), rng.normal(size=12)
    tau = np.empty(12)
    assert _raw_call(built, "safety_torque", [q, v, tau]) == 0
    v_inplace = v.copy()
    assert _raw_call(built, "safety_torque", [q, v_inplace, v_inplace]) == 0
    np.testing.assert_array_equal(v_inplace, tau)


HOSTILE = 'x"; system("rm -rf /"); //'


def test_hostile_names_cannot_inject_c(feet, tmp_path):
    pair_names = ['a"b', "c\\d", "e??/f", "g\nh */ i", "é:ü", "/* j"]
    lib = generate_c(HOSTILE, feet, pair_names, 12, tmp_path, "double")
    assert lib.prefix == "x_system_rm_rf"
    assert lib.pair_names == tuple(pair_names)  # the C string table round-trips byte for byte
    assert lib.model_name == HOSTILE
    # outside string literals, no trace of the name's C text
    code = re.sub(r'"(?:[^"\\\n]|\\.)*"', '""', lib.code.c_path.read_text() + lib.code.h_path.read_text())
    assert "system(" not in code and "rm -rf" not in code


@pytest.mark.parametrize("name, prefix", [
    ("solo12", "solo12"), ("Solo-12 v2", "solo_12_v2"), ("12dof", "hc_12dof"), ("", "hc_model"),
    ("strange", "hc_strange"), ("__x__", "x"), ("Ärm", "arm"), ("int", "int"),
])
def test_prefix_sanitisation(name, prefix):
    from hybrid_collision.codegen.naming import c_prefix

    assert c_prefix(name) == prefix


def test_long_names_stay_distinct():
    from hybrid_collision.codegen.naming import c_prefix

    a, b = c_prefix("r" * 50 + "_left"), c_prefix("r" * 50 + "_right")
    assert a != b and len(a) <= 32 and len(b) <= 32


def test_two_models_in_one_process(solo12, tmp_path):
    small = generate_c("robot_a", feet_functions(solo12.model, radius=0.01), NAMES, 12, tmp_path / "a")
    large = generate_c("robot_b", feet_functions(solo12.model, radius=0.05), NAMES, 12, tmp_path / "b")
    # same name, different content, loaded into the same process as well
    again = generate_c("robot_a", feet_functions(solo12.model, radius=0.03), NAMES, 12, tmp_path / "c")
    q = np.random.default_rng(8).uniform(-1, 1, (5, 12))
    da, db, dc = small.evaluate(q).distances, large.evaluate(q).distances, again.evaluate(q).distances
    np.testing.assert_allclose(da - db, 0.08, atol=1e-12)
    np.testing.assert_allclose(da - dc, 0.04, atol=1e-12)


def test_reload_from_description(built):
    code = GeneratedCode.from_json(built.code.meta_path)
    assert code == built.code
    lib = CompiledModel(built.library_path, built.code.meta_path)
    q = np.zeros(12)
    np.testing.assert_array_equal(lib.evaluate(q).distances, built.evaluate(q).distances)


def test_emission_is_deterministic(feet, tmp_path):
    a = emit_c("m", feet, NAMES, 12, tmp_path / "a")
    b = emit_c("m", feet, NAMES, 12, tmp_path / "b")
    assert a.c_path.read_bytes() == b.c_path.read_bytes()
    assert a.h_path.read_bytes() == b.h_path.read_bytes()


def test_unused_input_compiles(solo12, tmp_path):
    """kv = 0: the torque does not depend on v (an unused parameter must not break -Werror)."""
    lib = generate_c("no_damping", feet_functions(solo12.model, kv=0.0), NAMES, 12, tmp_path)
    q = np.random.default_rng(9).uniform(-1, 1, (20, 12))
    np.testing.assert_array_equal(lib.torque(q, np.zeros(12)), lib.torque(q, np.ones(12)))


def test_structural_zeros_written(built):
    """Jacobian entries of unrelated legs are structural zeros: written as 0 though never computed."""
    q = np.random.default_rng(10).uniform(-1, 1, 12)
    J = built.evaluate(q).jacobians
    fl_fr = NAMES.index("FL_FOOT:FR_FOOT")
    np.testing.assert_array_equal(J[fl_fr, 6:], 0.0)  # hind-leg joints
    assert np.all(J[fl_fr, :6] != 0)


def test_contract_errors(feet, tmp_path):
    with pytest.raises(hc.ConfigError, match="'distances'"):
        emit_c("m", {"safety_torque": feet["safety_torque"]}, NAMES, 12, tmp_path)
    with pytest.raises(hc.ConfigError, match="shapes"):
        emit_c("m", feet, NAMES[:5], 12, tmp_path)
    with pytest.raises(hc.ConfigError, match="C identifier"):
        emit_c("m", {**feet, "Bad-Name": feet["distances"]}, NAMES, 12, tmp_path)
    with pytest.raises(hc.ConfigError, match="reserved"):
        emit_c("m", {**feet, "distances_batch": feet["distances"]}, NAMES, 12, tmp_path)
    with pytest.raises(hc.ConfigError, match="precision"):
        emit_c("m", feet, NAMES, 12, tmp_path, precision="half")
    with pytest.raises(hc.ConfigError, match="509"):
        emit_c("m", feet, NAMES[:5] + ["x" * 600], 12, tmp_path)


def _min_max_function():
    """Minima and maxima of the input against constants (both operand orders, the clamp chain of
    the segment kernel, negative and tiny constants) and against each other."""
    x = ca.SX.sym("x", 2)
    a, b = x[0], x[1]
    exprs = [
        ca.fmax(a, 0), ca.fmin(a, 1), ca.fmin(ca.fmax(a, 0), 1), ca.fmax(0, a), ca.fmin(1, a),
        ca.fmax(a, -2.5), ca.fmin(a, -2.5), ca.fmax(a, 1e-300), ca.fmin(ca.fmax(b * a, 0), 1),
        ca.fmin(a, b), ca.fmax(a, b),
    ]
    q = ca.SX.sym("q", 2)
    dist = ca.Function("distances", [q], [ca.sum1(q), ca.DM.ones(1, 2) @ ca.SX.eye(2)], ["q"], ["d", "J"])
    return {"distances": dist, "minmax": ca.Function("minmax", [x], [ca.vertcat(*exprs)], ["x"], ["y"])}


def _c_min(a, b):
    return np.where(a < b, a, b)  # the emitted (a < b) ? a : b


def _c_max(a, b):
    return np.where(a > b, a, b)


@pytest.mark.parametrize("precision", ["double", "float"])
def test_min_max_against_constants_exact(precision, tmp_path):
    """Min/max against a constant read the constant from a variable the compiler cannot fold
    (so gcc emits minsd/maxsd instead of branching on the clamps): the values are exactly those
    of the C expressions with the literal, signed zeros included."""
    lib = generate_c("minmax", _min_max_function(), ["p"], 2, tmp_path, precision)
    src = lib.code.c_path.read_text()
    body = src[src.index("static void HCi_eval_minmax"):]
    body = body[:body.index("\n}\n")]
    assert "o0 = u0_0 - u0_0;" in body and re.search(r"o\d = o0 \+ 1\.0f?;", body)
    assert not re.search(r"[<>] \(?-?\d", body)  # no literal bound left in a min/max
    dt = np.float32 if precision == "float" else np.float64
    vals = np.array([-3.0, -2.5, -1.0, -1e-300, -0.0, 0.0, 1e-300, 0.25, 1.0, 1.5, 2.0], dt)
    x = np.array(list(itertools.product(vals, vals)), dt)
    (y,), bad = lib.call("minmax", x)
    assert bad == 0
    a, b = x[:, 0], x[:, 1]
    zero, one, k25, tiny = dt(0.0), dt(1.0), dt(-2.5), dt(1e-300)
    ref = [
        _c_max(a, zero), _c_min(a, one), _c_min(_c_max(a, zero), one), _c_max(zero, a), _c_min(one, a),
        _c_max(a, k25), _c_min(a, k25), _c_max(a, tiny), _c_min(_c_max(b * a, zero), one),
        _c_min(a, b), _c_max(a, b),
    ]
    for i, r in enumerate(ref):
        np.testing.assert_array_equal(y[:, i], r, err_msg=f"expression {i}")
        if i not in (3, 4):  # fmax(0, a), fmin(1, a): CasADi may swap the operands (sign of 0)
            np.testing.assert_array_equal(np.signbit(y[:, i]), np.signbit(r), err_msg=f"expression {i}")


def test_negative_zero_bound_keeps_its_literal():
    """``o0 + (-0.0)`` would be +0: a -0 bound stays a literal."""
    from hybrid_collision.codegen import emit

    ops = emit._Operands(emit._Math("double"))
    ops.const[1], ops.text[1] = -0.0, "(-0.0)"
    ops.const[2], ops.text[2] = 2.0, "2.0"
    assert ops.opaque_constant(1) == ("(-0.0)", frozenset())
    assert ops.opaque_constant(2) == ("o1", frozenset({"o1"}))
    assert ops.opaque == {0.0: "o0", 2.0: "o1"}


def test_interleave_keeps_dependencies():
    """The interleaved order is a permutation of the statements in which every value is computed
    before it is read; a group longer than the limit stays whole."""
    from hybrid_collision.codegen import emit

    rng = np.random.default_rng(0)
    stmts, names, n = [], [], 0
    sizes = [5, 30, 2, 17, emit._INTERLEAVE_MAX_GROUP + 5, 8, 1, 12, 40, 3]
    for size in sizes:
        for _ in range(size - 1):
            reads = set(rng.choice(names, size=min(len(names), 3), replace=False)) if names else set()
            stmts.append((f"w{n}", "x", frozenset(reads | {"u0_0", "o0"})))
            names.append(f"w{n}")
            n += 1
        stmts.append((None, f"y0[{len(sizes)}] = w{n - 1}", frozenset({f"w{n - 1}"})))
    out = emit._interleave(stmts, 4)
    assert sorted(map(repr, out)) == sorted(map(repr, stmts))
    seen: set[str] = set()
    for target, _, reads in out:
        assert all(r in seen for r in reads if r.startswith("w"))
        if target is not None:
            seen.add(target)
    big = stmts[sum(sizes[:4]):sum(sizes[:5])]
    start = out.index(big[0])
    assert out[start:start + len(big)] == big
