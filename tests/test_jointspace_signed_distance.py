"""Signed joint-space distance (eq. 5–7): brute force over periodic images, sign, gradient."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import hybrid_collision as hc
from hybrid_collision.errors import InputError
from hybrid_collision.jointspace.box import JointBox
from hybrid_collision.jointspace.dataset import sample_dataset
from hybrid_collision.jointspace.oracle import CollisionOracle
from hybrid_collision.jointspace.presets import solo12_shoulder
from hybrid_collision.jointspace.signed_distance import SurfaceDistance


@pytest.fixture(scope="module")
def solo():
    return hc.load_robot("solo12")


@pytest.fixture(scope="module")
def ds2(solo):
    return sample_dataset(solo12_shoulder(solo, "FL", 2), 2500, 300, seed=7, progress=False)


@pytest.fixture(scope="module")
def ds3(solo):
    return sample_dataset(solo12_shoulder(solo, "FL", 3), 3000, 600, seed=8, progress=False)


def brute_force(q, surface, box):
    """min over every surface point and every periodic image (3^p shifts, diagonals included)."""
    best = np.full(len(q), np.inf)
    for shift in box.images():
        img = surface + shift
        d = np.linalg.norm(q[:, None, :] - img[None, :, :], axis=2).min(axis=1)
        best = np.minimum(best, d)
    return best


@pytest.mark.parametrize("which", ["ds2", "ds3"])
def test_distance_is_brute_force_minimum(which, request):
    ds = request.getfixturevalue(which)
    box = ds.joint_box
    rows = np.random.default_rng(0).choice(ds.n_random, 400, replace=False)
    want = brute_force(ds.q[rows], ds.surface, box)
    assert np.allclose(np.abs(ds.d[rows]), want, atol=1e-12)
    # and on fresh points, with the witness at that distance
    field = ds.surface_distance()
    q = box.uniform(300, np.random.default_rng(1))
    dist, witness, diff, _ = field.query(q)
    assert np.allclose(dist, brute_force(q, ds.surface, box), atol=1e-12)
    assert np.allclose(np.linalg.norm(box.difference(q, witness), axis=1), dist, atol=1e-12)
    assert np.all(witness >= box.lower) and np.all(witness < box.upper)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000), st.sampled_from([(True, True), (True, False), (False, False), (False, True, True)]))
def test_toroidal_tree_matches_images(seed, periodic):
    """Mixed periodic / bounded boxes, synthetic surfaces."""
    k = len(periodic)
    rng = np.random.default_rng(seed)
    lower = rng.uniform(-4, 0, k)
    span = np.where(periodic, 2 * np.pi, rng.uniform(0.5, 3, k))
    box = JointBox(lower=lower, upper=lower + span, periodic=np.array(periodic))
    surface = box.uniform(int(rng.integers(1, 60)), rng)
    q = box.uniform(50, rng)
    field = SurfaceDistance(surface, box)
    dist, _, _, _ = field.query(q)
    assert np.allclose(dist, brute_force(q, surface, box), atol=1e-12)


@pytest.mark.parametrize("which", ["ds2", "ds3"])
def test_sign_agrees_with_mesh_collision(solo, which, request):
    ds = request.getfixturevalue(which)
    k = ds.q.shape[1]
    oracle = CollisionOracle(solo12_shoulder(solo, "FL", k))
    exact = oracle.in_collision(ds.q)
    assert np.array_equal(exact, ds.in_collision)
    assert np.all(ds.d[exact] <= 0) and np.all(ds.d[~exact] >= 0)
    assert np.all(ds.d[ds.is_surface] == 0)
    assert np.all(ds.d[~ds.is_surface] != 0)


@pytest.mark.parametrize("which", ["ds2", "ds3"])
def test_gradient_matches_finite_differences(solo, which, request):
    ds = request.getfixturevalue(which)
    k = ds.q.shape[1]
    oracle = CollisionOracle(solo12_shoulder(solo, "FL", k))
    field = ds.surface_distance()
    q = ds.q[: ds.n_random][:300]
    # away from medial lines (ties between the two nearest surface points) and from S itself
    dists, _ = field.nearest(q, k=2)
    keep = (dists[:, 1] - dists[:, 0] > 1e-5) & (dists[:, 0] > 1e-4)
    q = q[keep]
    assert len(q) > 250
    jac = field.signed(q, oracle.in_collision(q)).jacobian
    assert np.allclose(np.linalg.norm(jac, axis=1), 1.0, atol=1e-12)
    eps = 1e-6
    fd = np.empty_like(q)
    for j in range(k):
        e = np.zeros(k)
        e[j] = eps
        dp = field.signed(q + e, oracle.in_collision(q + e)).d
        dm = field.signed(q - e, oracle.in_collision(q - e)).d
        fd[:, j] = (dp - dm) / (2 * eps)
    assert np.allclose(jac, fd, atol=1e-6)
    # the stored labels are these gradients
    assert np.allclose(ds.jacobian[: ds.n_random][:300][keep], jac, atol=1e-12)


def test_surface_rows_carry_unit_normals_towards_free_space(ds2):
    n = ds2.jacobian[ds2.is_surface]
    assert np.allclose(np.linalg.norm(n, axis=1), 1.0)
    along = ds2.joint_box.difference(ds2.surface_outside, ds2.surface_inside)
    assert np.all(np.einsum("ij,ij->i", n, along) > 0)


def test_eq7_form(ds2):
    """JS = (qR − qw) / dS with the witness image nearest qR."""
    r = ~ds2.is_surface
    box = ds2.joint_box
    diff = box.difference(ds2.q[r], ds2.witness[r])
    assert np.allclose(ds2.jacobian[r], diff / ds2.d[r, None], atol=1e-12)


def test_bad_input(ds2):
    field = ds2.surface_distance()
    with pytest.raises(InputError, match="in_collision"):
        field.signed(np.zeros((3, 2)), np.zeros(3))
    with pytest.raises(InputError, match="NaN"):
        field.query([[np.nan, 0.0]])
    with pytest.raises(InputError, match="no points"):
        SurfaceDistance(np.zeros((0, 2)), ds2.joint_box)
