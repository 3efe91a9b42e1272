"""The shipped Solo12 model (``hc.load_model("solo12")``) against the truth, where it matters most.

* Compiled to C, it computes the numpy reference's distances, Jacobians and safety torque.
* Learned shoulder pairs near their collision surface: every configuration that coal says collides
  has model distance ≤ 0 — and the same check finds false negatives once every prediction is
  raised by 2 mrad (the check is sharp enough to see a calibration that is off by that much).
* Capsule pairs near contact: capsule distance ≤ exact mesh distance — and the same check catches
  capsules shrunk by 0.5 mm.
* The safety torque alone pushes the active pairs apart (and its negative would not).

The near-surface points come from a bisection of our own along segments between free and
colliding (HAA, HFE) configurations, labelled by coal through Pinocchio (other joints at 0), not
from the library's samplers or oracle. Where to look is steered by the model itself (where its
zero level comes closest to the true surface); what is checked is coal's answer at the points.
"""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin
import pytest

import hybrid_collision as hc
from hybrid_collision.capsules.capsule import Capsule
from hybrid_collision.model import HybridCollisionModel

#: the shipped model lists its capsule rows (metres) first, then its learned rows (radians)
N_CAPSULE_PAIRS = hc.load_model("solo12", backend="numpy").units.count("m")
SHIFT = 0.002  # rad: raise of every learned prediction the near-surface check must detect
SHRINK = 0.0005  # m: capsule radius reduction the near-contact check must detect


@pytest.fixture(scope="module")
def shipped():
    return hc.load_model("solo12", backend="numpy")


def _uniform(n, seed):
    return np.random.default_rng(seed).uniform(-np.pi, np.pi, (n, 12))


# ============================================================================ 2. compiled to C


def test_shipped_model_compiled_to_c_matches_numpy(shipped, tmp_path):
    lib = hc.generate_c(shipped, tmp_path)
    assert list(lib.pair_names) == shipped.pair_names
    q = _uniform(3000, seed=0)
    v = np.random.default_rng(1).normal(scale=2.0, size=q.shape)
    ref, out = shipped.evaluate(q), lib.evaluate(q)
    assert (ref.distances[:, :N_CAPSULE_PAIRS] < 0).sum() > 100  # penetrating capsules
    assert (ref.distances[:, N_CAPSULE_PAIRS:] < 0).sum() > 1000  # shoulders predicted in collision
    np.testing.assert_allclose(out.distances, ref.distances, rtol=0, atol=1e-12)
    np.testing.assert_allclose(out.jacobians, ref.jacobians, rtol=0, atol=1e-12)
    ctrl = hc.SafetyController(shipped)
    for vel in (v, np.zeros_like(v)):
        parts = ctrl.compute(q, vel)
        assert parts.active.any(axis=1).mean() > 0.5
        saturated = np.abs(parts.unsaturated_torque).max(axis=1) > shipped.torque_limit
        assert saturated.any() and (~saturated & parts.active.any(axis=1)).any()
        np.testing.assert_allclose(lib.torque(q, vel), parts.torque, rtol=0, atol=1e-11)


# ============================================================================ 3a. learned pairs


class PairCollision:
    """Exact mesh collision of two bodies (coal via Pinocchio) at (HAA, HFE) = x, other joints 0.
    Every configuration asked and its answer are recorded."""

    def __init__(self, robot, body_a, body_b, indices):
        geom = pin.GeometryModel()
        local = {}
        for body in (body_a, body_b):
            for g in robot.body_geometry_ids(body):
                local[g] = geom.addGeometryObject(robot.collision_model.geometryObjects[g])
        for ga in robot.body_geometry_ids(body_a):
            for gb in robot.body_geometry_ids(body_b):
                geom.addCollisionPair(pin.CollisionPair(local[ga], local[gb]))
        assert geom.collisionPairs
        self.pool = pin.GeometryPool(robot.model, geom, 1)
        self.nq = robot.model.nq
        self.indices = np.asarray(indices)
        self.asked: list[np.ndarray] = []
        self.answers: list[np.ndarray] = []

    def full_q(self, x):
        q = np.zeros((len(x), self.nq))
        q[:, self.indices] = x
        return q

    def __call__(self, x) -> np.ndarray:
        x = np.asarray(x, dtype=float).reshape(-1, 2)
        if len(x) == 0:
            return np.zeros(0, dtype=bool)
        q = self.full_q(x)
        hit = pin.computeCollisionsInParallel(1, self.pool, np.asfortranarray(q.T), True)
        hit = np.asarray(hit, dtype=bool).copy()
        self.asked.append(q)
        self.answers.append(hit)
        return hit

    def record(self):
        return np.concatenate(self.asked), np.concatenate(self.answers)


def bisect(collides, free, hit, steps):
    """Shrink segments [free, hit] (free: no collision, hit: collision) ``steps`` times; the
    returned ``hit`` ends collide and lie within |hit − free| / 2**steps of the surface."""
    free, hit = free.copy(), hit.copy()
    for _ in range(steps):
        mid = 0.5 * (free + hit)
        c = collides(mid)
        hit[c], free[~c] = mid[c], mid[~c]
    return hit


def level_points(f, level, n):
    """Points where ``f`` crosses ``level`` on the edges of an n × n grid of [−π, π)²
    (periodic), by linear interpolation along each edge."""
    g = np.linspace(-np.pi, np.pi, n, endpoint=False)
    grid = np.stack(np.meshgrid(g, g, indexing="ij"), -1)
    values = f(grid.reshape(-1, 2)).reshape(n, n) - level
    out = []
    for axis in (0, 1):
        nxt = np.roll(values, -1, axis)
        edge = (values > 0) != (nxt > 0)
        t = values[edge] / (values[edge] - nxt[edge])
        p = grid[edge].copy()
        p[:, axis] += t * (2 * np.pi / n)
        out.append(p)
    return np.concatenate(out)


def onto_surface(collides, inside, outside, steps):
    """Bisect the segments whose ``inside`` end collides and ``outside`` end is free."""
    ok = collides(inside) & ~collides(outside)
    return bisect(collides, outside[ok], inside[ok], steps)


def probe_learned_pair(model, pair, seed):
    """Ask coal about configurations on and near the collision surface of one shoulder pair.

    1. Random free–colliding segments, bisected to 0.5 mrad (coverage of the whole surface).
    2. The model's own decision boundary (prediction 0): any collision there is a false negative.
    3. Where the model is tight: points on its −4 mrad level, the colliding ones bisected outwards
       (along its gradient) onto the surface; then, around the 3 best of those, a fine scan along
       the surface (1 mrad apart). Returns the recorder (every configuration asked, its answer).
    """
    rng = np.random.default_rng(seed)
    body_a, body_b = pair.name.split(":")
    collides = PairCollision(model.robot, body_a, body_b, pair.indices)

    def f(x):  # the pair's learned prediction (as in the model), on (HAA, HFE)
        return pair.approximator.predict(x * pair.signs)

    def normal(x):
        g = pair.approximator.gradient(x * pair.signs) * pair.signs
        return g / np.linalg.norm(g, axis=1, keepdims=True)

    x = rng.uniform(-np.pi, np.pi, (600, 2))
    c = collides(x)
    assert 0.2 < c.mean() < 0.6
    bisect(collides, x[~c][rng.integers((~c).sum(), size=80)], x[c][rng.integers(c.sum(), size=80)], 12)
    collides(level_points(f, 1e-9, 250))
    p = level_points(f, -0.004, 400)
    p = p[collides(p)]
    assert len(p) > 20, "the model is nowhere within 4 mrad of the surface: the search has nothing to refine"
    surface = onto_surface(collides, p, p + 0.01 * normal(p), 6)
    best = []
    for i in np.argsort(f(surface))[::-1]:
        if all(np.linalg.norm(surface[i] - surface[j]) > 0.05 for j in best):
            best.append(i)
        if len(best) == 3:
            break
    for i in best:
        n = normal(surface[i][None])[0]
        along = surface[i] + np.linspace(-0.02, 0.02, 21)[:, None] * np.array([-n[1], n[0]])
        nrm = normal(along)
        onto_surface(collides, along - 0.006 * nrm, along + 0.006 * nrm, 6)
    return collides


@pytest.fixture(scope="module")
def learned_probes(shipped):
    """Per 2-D learned pair (the shoulders): (every configuration coal was asked about, coal's answer).
    The 3-D base vs lower-leg pairs are checked at the robot level (test_model's 10 000 configurations,
    benchmarks/robot_coverage.py)."""
    two_d = [pair for pair in shipped.learned_pairs if len(pair.joints) == 2]
    assert len(two_d) == 4
    return {pair.name: probe_learned_pair(shipped, pair, seed=k).record() for k, pair in enumerate(two_d)}


def learned_false_negatives(model, probes):
    """Per learned pair: the configurations coal says collide and the model predicts free (d > 0),
    and the largest model distance over the colliding ones."""
    out = {}
    for pair in model.learned_pairs:
        if pair.name not in probes:
            continue
        k = model.pair_names.index(pair.name)
        q, hit = probes[pair.name]
        d = model.evaluate(q[hit], jacobians=False).distances[:, k]
        out[pair.name] = (q[hit][d > 0], d.max())
    return out


def test_learned_pairs_no_false_negative_near_surface(shipped, learned_probes):
    for name, (q, hit) in learned_probes.items():
        assert hit.sum() > 500 and (~hit).sum() > 500, name
    for name, (missed, d_max) in learned_false_negatives(shipped, learned_probes).items():
        assert len(missed) == 0, (name, d_max, missed[:3])


def test_learned_check_catches_a_2mrad_shift(shipped, learned_probes):
    """The same check on a model whose learned predictions are 2 mrad higher (offset − 0.002:
    ``predict = raw − offset``) finds colliding configurations predicted free on every pair."""
    shifted = hc.load_model("solo12", backend="numpy")
    assert len({id(p.approximator) for p in shifted.learned_pairs}) == len(shifted.learned_pairs)
    for pair in shifted.learned_pairs:
        pair.approximator.offset -= SHIFT
    shifted.set_backend("numpy")
    q = _uniform(50, seed=3)
    raised = shifted.evaluate(q).distances - shipped.evaluate(q).distances
    np.testing.assert_allclose(raised[:, N_CAPSULE_PAIRS:], SHIFT, rtol=0, atol=1e-12)  # the sign convention
    assert not raised[:, :N_CAPSULE_PAIRS].any()
    for name, (missed, d_max) in learned_false_negatives(shifted, learned_probes).items():
        assert len(missed) > 0, (name, d_max)


# ============================================================================ 3b. capsule pairs


class MeshDistance:
    """Exact mesh distance (coal) of the two bodies of a pair at q; 0 when the meshes collide."""

    def __init__(self, robot):
        self.robot = robot
        self.data = robot.model.createData()
        self.geom_data = pin.GeometryData(robot.collision_model)
        self.distance_request, self.collision_request = coal.DistanceRequest(), coal.CollisionRequest()

    def __call__(self, q, body_a, body_b) -> float:
        robot, objects = self.robot, self.robot.collision_model.geometryObjects
        pin.updateGeometryPlacements(robot.model, self.data, robot.collision_model, self.geom_data, q)
        place = [coal.Transform3s(m.rotation, m.translation) for m in self.geom_data.oMg]
        best = np.inf
        for ga in robot.body_geometry_ids(body_a):
            for gb in robot.body_geometry_ids(body_b):
                a, b = objects[ga].geometry, objects[gb].geometry
                if coal.collide(a, place[ga], b, place[gb], self.collision_request, coal.CollisionResult()):
                    return 0.0
                dist = coal.distance(a, place[ga], b, place[gb], self.distance_request, coal.DistanceResult())
                best = min(best, dist)
        return best


def _leg_joints(body):
    leg = ("FL", "FR", "HL", "HR").index(body[:2])
    return [3 * leg, 3 * leg + 1, 3 * leg + 2]


@pytest.fixture(scope="module")
def capsule_contacts(shipped):
    """Near-contact configurations of the capsule pairs with their exact mesh distance:
    (q (N, 12), pair index (N,), mesh distance (N,)).

    Random configurations (half with the right legs mirroring the left ones, which brings the legs
    together) whose capsule distance is in [−1, 4] mm; then, from the 8 with the smallest
    mesh − capsule gap, a random search over the two legs' joints for smaller gaps (where both
    capsules hug their meshes)."""
    rng = np.random.default_rng(7)
    mesh = MeshDistance(shipped.robot)
    pairs = [(p.body_a, p.body_b) for p in shipped.capsule_pairs]
    q = rng.uniform(-np.pi, np.pi, (3000, 12))
    for left, right in ((0, 3), (6, 9)):
        q[:1500, right] = -q[:1500, left] + rng.normal(0, 0.1, 1500)
        q[:1500, right + 1:right + 3] = q[:1500, left + 1:left + 3] + rng.normal(0, 0.1, (1500, 2))
    d = shipped.capsule_model.evaluate(q, jacobians=False).distances
    near = np.argwhere((d > -0.001) & (d < 0.004))
    near = near[rng.permutation(len(near))[:400]]
    qs, ks = [q[near[:, 0]]], [near[:, 1]]
    ms = [np.array([mesh(q[i], *pairs[k]) for i, k in near])]
    gap = ms[0] - d[near[:, 0], near[:, 1]]
    for s in np.argsort(gap)[:8]:
        (i, k), x, best, sigma = near[s], q[near[s][0]].copy(), gap[s], 0.02
        joints = _leg_joints(pairs[k][0]) + _leg_joints(pairs[k][1])
        for _ in range(8):
            kids = np.repeat(x[None], 5, axis=0)
            kids[:, joints] += sigma * rng.normal(size=(5, len(joints)))
            mk = np.array([mesh(c, *pairs[k]) for c in kids])
            gk = mk - shipped.capsule_model.evaluate(kids, jacobians=False).distances[:, k]
            qs.append(kids), ks.append(np.full(5, k)), ms.append(mk)
            j = int(np.argmin(gk))
            x, best, sigma = (kids[j], gk[j], sigma * 1.2) if gk[j] < best else (x, best, sigma * 0.6)
    return np.concatenate(qs), np.concatenate(ks), np.concatenate(ms)


def capsule_violations(model, contacts, tol=1e-6):
    """Near-contact configurations where the model's capsule distance exceeds the mesh distance
    (by more than coal's tolerance): meshes colliding or closer than the capsules say."""
    q, k, mesh_d = contacts
    d = model.capsule_model.evaluate(q, jacobians=False).distances[np.arange(len(q)), k]
    return d - mesh_d > tol, mesh_d - d


def test_shipped_capsules_contain_meshes_near_contact(shipped, capsule_contacts):
    q, k, mesh_d = capsule_contacts
    assert len(q) > 500 and len(set(k.tolist())) >= 10 and (mesh_d == 0).sum() > 10
    bad, gap = capsule_violations(shipped, capsule_contacts)
    assert not bad.any(), (gap.min(), [shipped.pair_names[i] for i in k[bad][:3]])
    assert gap.min() < 2e-4  # the search did reach configurations where both capsules are tight


def test_capsule_check_catches_a_half_millimetre_shrink(shipped, capsule_contacts):
    shrunk_capsules = {body: Capsule(c.a, c.b, c.radius - SHRINK) for body, c in shipped.capsules.items()}
    shrunk = HybridCollisionModel(shipped.name, shipped.robot, shipped.robot_source, shipped.capsule_pairs,
                                  shrunk_capsules, shipped.learned_pairs, shipped.gains, shipped.torque_limit,
                                  backend="numpy")
    q = capsule_contacts[0][:20]
    grown = shrunk.capsule_model.evaluate(q).distances - shipped.capsule_model.evaluate(q).distances
    np.testing.assert_allclose(grown, 2 * SHRINK, rtol=0, atol=1e-12)  # both capsules of a pair shrink
    bad, gap = capsule_violations(shrunk, capsule_contacts)
    assert bad.sum() >= 10, gap.min()


# ============================================================================ 4. directions


def _active_samples(model, kind, n, seed):
    """Configurations with exactly one active pair (d < d0), of the given kind."""
    rng = np.random.default_rng(seed)
    q = rng.uniform(-np.pi, np.pi, (n, 12))
    if kind == "capsule":  # shoulders away from the base, legs mirrored: lower legs meet
        q[:, [0, 3, 6, 9]] = rng.uniform(-0.4, 0.4, (n, 4))
        q[:, [1, 4, 7, 10]] = rng.uniform(-1.2, 1.2, (n, 4))
        for left, right in ((0, 3), (6, 9)):
            q[:, right] = -q[:, left] + rng.normal(0, 0.1, n)
            q[:, right + 1:right + 3] = q[:, left + 1:left + 3] + rng.normal(0, 0.1, (n, 2))
    active = model.evaluate(q, jacobians=False).distances < model.gains.d0
    one = active.sum(axis=1) == 1
    pair = active.argmax(axis=1)
    keep = one & ((pair < N_CAPSULE_PAIRS) if kind == "capsule" else (pair >= N_CAPSULE_PAIRS))
    return q[keep], pair[keep]


def _step_directions(model, q, tau, metric):
    """A small step's direction from the torque: τ itself (a gradient step) or M(q)⁻¹ τ (the
    acceleration the torque alone gives the robot at rest)."""
    if metric == "identity":
        u = tau.copy()
    else:
        data = model.robot.model.createData()
        u = np.empty_like(tau)
        for i, (qi, ti) in enumerate(zip(q, tau)):
            M = pin.crba(model.robot.model, data, qi)
            M = np.triu(M) + np.triu(M, 1).T
            u[i] = np.linalg.solve(M, ti)
    return u / np.linalg.norm(u, axis=1, keepdims=True)


def distance_changes(model, q, tau, metric, eps=1e-6):
    """d(q + ε u) − d(q), u the unit step direction of τ."""
    u = _step_directions(model, q, tau, metric)
    return (model.evaluate(q + eps * u, jacobians=False).distances - model.evaluate(q, jacobians=False).distances)


@pytest.mark.parametrize("metric", ["identity", "mass"])
@pytest.mark.parametrize("kind", ["capsule", "learned"])
def test_lone_active_pair_is_pushed_apart(shipped, kind, metric):
    """One active pair k: τ = s J_kᵀ f_k (s ∈ (0, 1] the saturation, f_k = ke (d0 − d) > 0), so
    J_k τ = s f_k |J_k|² > 0 and J_k M⁻¹ τ = s f_k J_k M⁻¹ J_kᵀ > 0: d_k grows, for −τ it shrinks."""
    q, k = _active_samples(shipped, kind, 3000 if kind == "capsule" else 600, seed=11)
    assert len(q) >= 40, len(q)
    q, k = q[:60], k[:60]
    tau = hc.SafetyController(shipped).torque(q, np.zeros_like(q))
    assert np.all(np.linalg.norm(tau, axis=1) > 0)
    rows = np.arange(len(q))
    grow = distance_changes(shipped, q, tau, metric)[rows, k]
    assert np.all(grow > 0), grow.min()
    shrink = distance_changes(shipped, q, -tau, metric)[rows, k]  # the flipped torque fails the test
    assert np.all(shrink < 0), shrink.max()


@pytest.mark.parametrize("metric", ["identity", "mass"])
def test_active_pairs_are_pushed_apart_on_the_whole(shipped, metric):
    """Several active pairs: single distances may shrink (the pairs pull against each other), but
    Σ_k f_k ḋ_k = fᵀ J (s Jᵀ f) = s |Jᵀ f|² > 0 (with M⁻¹: s fᵀ J M⁻¹ Jᵀ f > 0) — the step
    decreases the spring potential Σ ke (d0 − d)² / 2. For −τ the sum is negative."""
    q = _uniform(600, seed=12)
    d = shipped.evaluate(q, jacobians=False).distances
    active = d < shipped.gains.d0
    f = np.where(active, shipped.gains.ke * (shipped.gains.d0 - d), 0.0)  # eq. 9 with v = 0
    tau = hc.SafetyController(shipped).torque(q, np.zeros_like(q))
    several = (active.sum(axis=1) >= 2) & (np.linalg.norm(tau, axis=1) > 1e-3)
    both = several & active[:, :N_CAPSULE_PAIRS].any(axis=1) & active[:, N_CAPSULE_PAIRS:].any(axis=1)
    assert several.sum() > 100 and both.sum() > 20
    q, f, tau = q[several], f[several], tau[several]
    work = np.sum(f * distance_changes(shipped, q, tau, metric), axis=1)
    assert np.all(work > 0), work.min()
    flipped = np.sum(f * distance_changes(shipped, q, -tau, metric), axis=1)
    assert np.all(flipped < 0), flipped.max()
