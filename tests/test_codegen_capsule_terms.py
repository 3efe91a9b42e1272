"""The code generator's capsule pieces: the one-square-root normal (numpy and CasADi) against the
segment kernel's own ``contact_normal``, the static segment lengths of :class:`CasadiOps`, and
the reciprocal-product Jacobian row against Pinocchio's frame Jacobians."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from hybrid_collision.capsules.segment import closest_parameters, contact_normal
from hybrid_collision.codegen.capsule_terms import JointMoments, contact_normal_one_sqrt, jacobian_row
from hybrid_collision.codegen.casadi_ops import CasadiOps
from hybrid_collision.codegen.kinematics import SymbolicKinematics

FAMILIES = ("generic", "parallel", "collinear", "crossing", "point-segment", "coincident points",
            "distinct points", "point on segment")
POINT_A = {"point-segment", "coincident points", "distinct points"}  # segment A has zero length
POINT_B = {"coincident points", "distinct points", "point on segment"}  # segment B has zero length


def segment_family(name, n=300, seed=0, la=1.3, lb=0.8):
    """Segment pairs of one kind; directions of fixed lengths ``la``, ``lb`` (as a capsule axis
    rotated by the kinematics), so they can be declared static."""
    rng = np.random.default_rng(seed)

    def directions(length):
        d = rng.normal(size=(n, 3))
        return length * d / np.linalg.norm(d, axis=-1, keepdims=True)

    a0, b0 = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    u, w = directions(la), directions(lb)
    if name == "parallel":
        w = u * (lb / la)
    elif name == "collinear":
        w = u * (lb / la)
        b0 = a0 + 0.3 * u
    elif name == "crossing":
        b0 = a0 + 0.4 * u - 0.5 * w
    elif name == "coincident points":
        b0 = a0.copy()
    elif name == "point on segment":
        a0 = b0 - 0.5 * u
    if name in POINT_A:
        u = np.zeros_like(u)
    if name in POINT_B:
        w = np.zeros_like(w)
    return a0, a0 + u, b0, b0 + w, u, w


def _witness(a0, a1, b0, b1):
    s, t = closest_parameters(a0, a1, b0, b1)
    return a0 + s[:, None] * (a1 - a0), b0 + t[:, None] * (b1 - b0)


@pytest.mark.parametrize("family", FAMILIES)
def test_one_sqrt_normal_equals_kernel_normal_numpy(family):
    a0, a1, b0, b1, _, _ = segment_family(family)
    pa, pb = _witness(a0, a1, b0, b1)
    ref_n, ref_d = contact_normal(a0, a1, b0, b1, pa, pb)
    n, d = contact_normal_one_sqrt(a0, a1, b0, b1, pa, pb)
    np.testing.assert_allclose(n, ref_n, rtol=0, atol=1e-14)
    np.testing.assert_allclose(d, ref_d, rtol=0, atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(n, axis=-1), 1.0, atol=1e-14)
    touching = ref_d <= 1e-15
    expected = family in ("collinear", "crossing", "coincident points", "point on segment")
    assert touching.all() if expected else not touching.any()


@pytest.mark.parametrize("static", [False, True])
@pytest.mark.parametrize("family", FAMILIES)
def test_casadi_replay_with_static_lengths(family, static):
    """Kernel + one-sqrt normal in CasADi (segment lengths declared constant, or not) equals numpy."""
    a0, a1, b0, b1, u, w = segment_family(family, seed=1)
    pa_ref, pb_ref = _witness(a0, a1, b0, b1)
    ref_n, ref_d = contact_normal(a0, a1, b0, b1, pa_ref, pb_ref)
    ops = CasadiOps()
    x0, du, y0, dw = (ca.SX.sym(name, 3) for name in ("a0", "u", "b0", "w"))
    x1 = x0 if static and family in POINT_A else x0 + du
    y1 = y0 if static and family in POINT_B else y0 + dw
    if static:
        ops.known_direction(x0, x1, float(np.sum(u[0] ** 2)))
        ops.known_direction(y0, y1, float(np.sum(w[0] ** 2)))
    s, t = closest_parameters(x0, x1, y0, y1, ops)
    pa, pb = x0 + s * (x1 - x0), y0 + t * (y1 - y0)
    n, d = contact_normal_one_sqrt(x0, x1, y0, y1, pa, pb, ops)
    fn = ca.Function("f", [x0, du, y0, dw], [n, d, pa, pb])
    cn, cd, cpa, cpb = (np.asarray(x) for x in fn.map(len(a0))(a0.T, u.T, b0.T, w.T))
    np.testing.assert_allclose(cn.T, ref_n, rtol=0, atol=1e-12)
    np.testing.assert_allclose(cd.ravel(), ref_d, rtol=0, atol=1e-13)
    np.testing.assert_allclose(cpa.T, pa_ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(cpb.T, pb_ref, rtol=0, atol=1e-12)


def test_static_lengths_remove_branches():
    """A segment of known non-zero length: no test of ``d1·d1`` survives in the graph."""
    x0, du, y0, dw = (ca.SX.sym(name, 3) for name in ("a0", "u", "b0", "w"))
    sizes = []
    for static in (False, True):
        ops = CasadiOps()
        if static:
            ops.known_direction(x0, x0 + du, 1.0)
            ops.known_direction(y0, y0 + dw, 4.0)
        s, t = closest_parameters(x0, x0 + du, y0, y0 + dw, ops)
        sizes.append(ca.Function("f", [x0, du, y0, dw], [s, t]).n_instructions())
    assert sizes[1] < sizes[0] - 10


@pytest.mark.parametrize("bodies", [("FL_UPPER_LEG", "HR_LOWER_LEG"), ("FR_UPPER_LEG", "FR_LOWER_LEG"),
                                    ("base_link", "HL_LOWER_LEG")])
def test_jacobian_row_is_normal_times_point_velocity_difference(solo12, bodies):
    """``jacobian_row`` = n · (J_b(p) − J_a(p)) for a point p moving with body b resp. a
    (Pinocchio, eq. 2), and it is the same for every point of the normal line."""
    model = solo12.model
    kin = SymbolicKinematics(model)
    moments = JointMoments(kin)
    point, normal = ca.SX.sym("p", 3), ca.SX.sym("n", 3)
    fa, fb = (solo12.body_frame_id(b) for b in bodies)
    ja, jb = (int(model.frames[f].parentJoint) for f in (fa, fb))
    row = ca.Function("row", [kin.q, point, normal], [jacobian_row(kin, moments, normal, point, ja, jb)])
    data = model.createData()
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, 12)
        p = rng.normal(size=3) * 0.3
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        ref = []
        for f in (fa, fb):
            jac = pin.getFrameJacobian(model, data, f, pin.LOCAL_WORLD_ALIGNED)
            r = p - data.oMf[f].translation
            ref.append(jac[:3] - np.cross(r, jac[3:].T).T)  # J_t − [r]× J_R
        expected = n @ (ref[1] - ref[0])
        np.testing.assert_allclose(np.asarray(row(q, p, n)).ravel(), expected, rtol=0, atol=1e-12)
        np.testing.assert_allclose(np.asarray(row(q, p + 0.7 * n, n)).ravel(), expected, rtol=0, atol=1e-12)


def test_casadi_ops_where_is_static_for_constant_conditions():
    ops = CasadiOps()
    x, y = ca.SX.sym("x"), ca.SX.sym("y")
    assert ops.where(True, x, y) is x and ops.where(np.bool_(False), x, y) is y
    assert ops.where(ca.SX(1.0) > 0.5, x, y) is x
    assert ops.dot(ca.SX(3, 1), ca.SX(3, 1)) == 0.0
    assert str(ops.where(x > 0, x, y)).count("?") >= 1
