"""Every operation the C89 emitter translates, compiled strictly, against CasADi; compiler errors."""

import casadi as ca
import numpy as np
import pytest

import hybrid_collision as hc
from hybrid_collision.codegen.build import CompileError, compile_c, find_compiler
from hybrid_collision.codegen.emit import emit_c
from hybrid_collision.codegen.generate import generate_c


def _all_ops_function():
    """Every supported SX operation, fed from inputs mapped into each operation's domain."""
    x = ca.SX.sym("x", 4)
    a, b, c, s = x[0], x[1], x[2], x[3]
    t = ca.tanh(a)  # in (-1, 1)
    pos = ca.exp(b) + 0.5  # > 0.5
    big = 1 + pos  # > 1.5
    exprs = [
        a + b, a - b, a * b, a / pos, -a, ca.exp(a), ca.log(pos), ca.power(pos, b), a ** 3, pos ** 2.5,
        ca.sqrt(pos), a * a, 2 * a, ca.sin(a), ca.cos(a), ca.tan(t), ca.asin(t), ca.acos(t), ca.atan(a),
        a < b, a <= b, a == a, a != b, ca.logic_not(a < b), ca.logic_and(a < b, b < c),
        ca.logic_or(a < b, b < c), ca.floor(a), ca.ceil(a), ca.fmod(a, pos), ca.fabs(a), ca.sign(a),
        ca.sign(s * 0), ca.copysign(a, b), ca.if_else(a < b, ca.sin(c), ca.cos(c)), ca.fmin(a, b),
        ca.fmax(a, b), 1 / pos, ca.sinh(a), ca.cosh(a), ca.tanh(a), ca.asinh(a), ca.acosh(big),
        ca.atanh(t * 0.9), ca.atan2(a, b), ca.log1p(pos - 0.4), ca.log1p(1e-10 * a), ca.expm1(a),
        ca.expm1(1e-10 * a), ca.hypot(a, b), 3.25,
    ]
    out = ca.vertcat(*exprs)
    return ca.Function("ops", [x], [out, ca.jacobian(out, x)], ["x"], ["y", "dy"]), len(exprs)


@pytest.fixture(scope="module")
def ops():
    return _all_ops_function()


@pytest.mark.parametrize("precision, tol", [("double", 1e-13), ("float", 2e-5)])
def test_every_operation_matches_casadi(ops, precision, tol, tmp_path):
    f, n = ops
    # the contract needs a 'distances' entry; the operations go in as an extra function
    q = ca.SX.sym("q", 4)
    dist = ca.Function("distances", [q], [ca.sum1(q), ca.DM.ones(1, 4) @ ca.SX.eye(4)], ["q"], ["d", "J"])
    lib = generate_c("ops", {"distances": dist, "ops": f}, ["p"], 4, tmp_path, precision)
    x = np.random.default_rng(0).uniform(-2, 2, (500, 4))
    x[::7, 1] = x[::7, 0]  # ties for the comparisons, fmin/fmax
    (y, dy), bad = lib.call("ops", x)
    assert bad == 0 and y.shape == (500, n) and dy.shape == (500, n, 4)
    ref_y, ref_dy = (np.array(r) for r in f.map(500)(x.T))
    ref_dy = ref_dy.reshape(n, 500, 4).transpose(1, 0, 2)
    scale = 1 + np.abs(ref_y.T)
    np.testing.assert_allclose(y / scale, ref_y.T / scale, rtol=0, atol=tol)
    scale = 1 + np.abs(ref_dy)
    np.testing.assert_allclose(dy / scale, ref_dy / scale, rtol=0, atol=tol)


def test_unsupported_operation_is_named(tmp_path):
    q = ca.SX.sym("q", 2)
    f = ca.Function("distances", [q], [ca.erf(q[0]), ca.SX(1, 2)], ["q"], ["d", "J"])
    with pytest.raises(hc.ConfigError, match="OP_ERF"):
        emit_c("m", {"distances": f}, ["p"], 2, tmp_path)


def test_non_finite_constant_rejected(tmp_path):
    q = ca.SX.sym("q", 2)
    f = ca.Function("distances", [q], [q[0] * np.inf, ca.SX(1, 2)], ["q"], ["d", "J"])
    with pytest.raises(hc.ConfigError, match="non-finite constant"):
        emit_c("m", {"distances": f}, ["p"], 2, tmp_path)


def test_mx_function_is_expanded(tmp_path):
    q = ca.MX.sym("q", 2)
    f = ca.Function("distances", [q], [ca.sin(q[0]) * q[1], ca.jacobian(ca.sin(q[0]) * q[1], q)], ["q"], ["d", "J"])
    lib = generate_c("mx", {"distances": f}, ["p"], 2, tmp_path)
    d, J = lib.evaluate([0.5, 2.0])
    np.testing.assert_allclose(d, [np.sin(0.5) * 2.0], atol=1e-15)
    np.testing.assert_allclose(J, [[np.cos(0.5) * 2.0, np.sin(0.5)]], atol=1e-15)


def test_missing_compiler_is_explained(tmp_path):
    with pytest.raises(CompileError, match="no C compiler found.*no-such-cc-xyz"):
        find_compiler("no-such-cc-xyz")
    (tmp_path / "m.c").write_text("int f(void) { return 0; }\n")
    with pytest.raises(CompileError, match="install gcc"):
        compile_c(tmp_path / "m.c", cc="no-such-cc-xyz")


def test_compiler_message_is_shown(tmp_path):
    bad = tmp_path / "broken.c"
    bad.write_text("int f(void) { return undeclared_thing; }\n")
    with pytest.raises(CompileError, match="undeclared_thing"):
        compile_c(bad)
    # the strict flags are really applied: a C99 comment fails
    c99 = tmp_path / "c99.c"
    c99.write_text("int g(void) { return 0; } // C99 comment\n")
    with pytest.raises(CompileError, match="(C\\+\\+ style comments|ISO C90)"):
        compile_c(c99)
    assert compile_c(c99, strict=False).library.is_file()


def test_timing_harness_runs(tmp_path):
    """The C timing harness compiles against the generated header and reports per-call times."""
    from hybrid_collision.codegen.timing import time_c

    q = ca.SX.sym("q", 3)
    f = ca.Function("distances", [q], [ca.sin(q[0]) * q[1] + q[2], ca.jacobian(ca.sin(q[0]) * q[1] + q[2], q)],
                    ["q"], ["d", "J"])
    code = emit_c("timed", {"distances": f}, ["p"], 3, tmp_path)
    t = time_c(code, "distances", seconds=0.01, repeats=2)
    assert len(t.runs_us) == 2 and len(t.runs_batch_us) == 2 and t.calls_per_run >= 1000
    assert 0 < t.us_per_call < 1e3 and 0 < t.us_per_call_batch < 1e3
