"""All capsule pairs of a robot: distances and Jacobians at q (paper §II, eq. 2–3)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hybrid_collision.capsules.capsule import Capsule
from hybrid_collision.capsules.kinematics import frames_and_jacobians, point_jacobian
from hybrid_collision.capsules.segment import capsule_distance
from hybrid_collision.errors import ConfigError
from hybrid_collision.result import CollisionResult


#: Separates a body from its capsule index in a row name: ``torso_link#1`` is capsule 1 of a
#: body with several capsules (the C code keeps the name as a string literal).
CAPSULE_TAG = "#"

#: One body's capsules, as models and ``body_capsules`` hold them: one :class:`Capsule`, or a
#: tuple of two or more.
BodyCapsules = Capsule | tuple[Capsule, ...]


def capsules_of(value, body: str = "body") -> tuple[Capsule, ...]:
    """A body's capsules as a tuple (one :class:`Capsule`, or a non-empty sequence of them)."""
    if isinstance(value, Capsule):
        return (value,)
    if isinstance(value, (list, tuple)) and value and all(isinstance(c, Capsule) for c in value):
        return tuple(value)
    raise ConfigError(f"the capsules of {body!r} must be a Capsule or a non-empty list of Capsules, got {value!r}")


def normalise_capsules(capsules) -> dict[str, BodyCapsules]:
    """``{body: Capsule}`` for bodies with one capsule, ``{body: (Capsule, ...)}`` for several."""
    out: dict[str, BodyCapsules] = {}
    for body, value in dict(capsules).items():
        caps = capsules_of(value, body)
        out[body] = caps[0] if len(caps) == 1 else caps
    return out


@dataclass(frozen=True)
class CapsulePair:
    """One row: a capsule of body A against a capsule of body B.

    ``index_a`` / ``index_b``: which capsule of a body that carries several (``None`` for a body
    with one). The row name is ``A:B`` when both bodies carry one capsule, else each body with
    several is tagged with its capsule's index: ``A#0:B``, ``A#1:B#2``.
    """

    body_a: str
    body_b: str
    index_a: int | None = None
    index_b: int | None = None

    @property
    def name(self) -> str:
        return f"{_label(self.body_a, self.index_a)}:{_label(self.body_b, self.index_b)}"

    @property
    def bodies(self) -> tuple[str, str]:
        return self.body_a, self.body_b


def _label(body: str, index: int | None) -> str:
    return body if index is None else f"{body}{CAPSULE_TAG}{index}"


def pair_rows(body_a: str, body_b: str, capsules) -> list[CapsulePair]:
    """The rows of the body pair A:B: one per capsule of A times capsule of B (k_A · k_B), A's
    index outer; a single row ``A:B`` when both bodies carry one capsule."""
    k_a = len(capsules_of(capsules[body_a], body_a))
    k_b = len(capsules_of(capsules[body_b], body_b))
    ia = [None] if k_a == 1 else list(range(k_a))
    ib = [None] if k_b == 1 else list(range(k_b))
    return [CapsulePair(body_a, body_b, i, j) for i in ia for j in ib]


def check_rows(pairs: list[CapsulePair], capsules) -> None:
    """Every row names a capsule the body has (an index exactly for bodies with several), and every
    body pair has all its k_A · k_B rows: a body's capsules cover it only together."""
    groups: dict[tuple[str, str], set] = {}
    for pair in pairs:
        for body, index in ((pair.body_a, pair.index_a), (pair.body_b, pair.index_b)):
            if body not in capsules:
                raise ConfigError(f"capsule row {pair.name!r}: no capsule for body {body!r}; fit it or give it "
                                  "in the config")
            k = len(capsules_of(capsules[body], body))
            ok = index is None if k == 1 else (type(index) is int and 0 <= index < k)
            if not ok:
                want = "no index (it has one capsule)" if k == 1 else f"an index from 0 to {k - 1}"
                raise ConfigError(f"capsule row {pair.name!r}: body {body!r} needs {want}, got {index!r}")
        groups.setdefault(pair.bodies, set()).add((pair.index_a, pair.index_b))
    for (a, b), present in groups.items():
        missing = [p.name for p in pair_rows(a, b, capsules) if (p.index_a, p.index_b) not in present]
        if missing:
            raise ConfigError(f"capsule pair {a}:{b} lacks the rows {missing}: the capsules of a body cover "
                              "it only together, so every capsule of A must be checked against every capsule of B")


class CapsuleModel:
    """Distances ``d = ‖s_b − s_a‖ − r_a − r_b`` and Jacobians ``J = nᵀ (J_pb − J_pa)`` (eq. 3)
    of every capsule row, with ``n`` the unit normal from A to B (so ``J v = ḋ``, also for d < 0).

    ``pairs``: the rows (:class:`CapsulePair`, see :func:`pair_rows`); ``capsules``: per body one
    :class:`Capsule` or a tuple of several."""

    def __init__(self, robot, pairs: list[CapsulePair], capsules: dict):
        self.robot = robot
        self.pairs = list(pairs)
        self.capsules = normalise_capsules(capsules)
        check_rows(self.pairs, self.capsules)
        self.bodies = sorted({b for p in self.pairs for b in (p.body_a, p.body_b)}, key=self._body_order)
        self.frame_ids = [robot.body_frame_id(b) for b in self.bodies]
        frame_of = {b: i for i, b in enumerate(self.bodies)}
        # one entry per capsule: its body's frame (index into frame_ids) and its endpoints
        slots: dict[tuple[str, int | None], int] = {}
        frames, ends_a, ends_b, radii = [], [], [], []
        for body in self.bodies:
            caps = capsules_of(self.capsules[body], body)
            for k, cap in enumerate(caps):
                slots[(body, None if len(caps) == 1 else k)] = len(frames)
                frames.append(frame_of[body])
                ends_a.append(cap.a)
                ends_b.append(cap.b)
                radii.append(cap.radius)
        self._frame = np.array(frames, dtype=int)
        self._ia = np.array([slots[(p.body_a, p.index_a)] for p in self.pairs], dtype=int)
        self._ib = np.array([slots[(p.body_b, p.index_b)] for p in self.pairs], dtype=int)
        self._a = np.array(ends_a).reshape(-1, 3)
        self._b = np.array(ends_b).reshape(-1, 3)
        self._r = np.array(radii)
        self._data = robot.model.createData()

    def _body_order(self, body: str) -> int:
        return self.robot.body_frame_id(body)

    @property
    def pair_names(self) -> list[str]:
        return [p.name for p in self.pairs]

    def evaluate(self, q, jacobians: bool = True) -> CollisionResult:
        """Distances (..., P) and, if asked, Jacobians (..., P, n) at ``q`` (..., n) or (..., nq)."""
        q = self.robot.actuated_q(q)
        batch_shape = q.shape[:-1]
        flat = q.reshape(-1, q.shape[-1])
        rot, pos, jac = frames_and_jacobians(self.robot.model, self._data, flat, self.frame_ids, jacobians)
        # capsule endpoints in the world: (B, C, 3), C capsules on frames self._frame
        rot, pos = rot[:, self._frame], pos[:, self._frame]
        end_a = np.einsum("bfij,fj->bfi", rot, self._a) + pos
        end_b = np.einsum("bfij,fj->bfi", rot, self._b) + pos
        ia, ib = self._ia, self._ib
        res = capsule_distance(end_a[:, ia], end_b[:, ia], self._r[ia], end_a[:, ib], end_b[:, ib], self._r[ib])
        n = self.robot.nq
        if jacobians:
            fa, fb = self._frame[ia], self._frame[ib]
            jpa = point_jacobian(jac[:, fa], pos[:, ia], res.point_a)
            jpb = point_jacobian(jac[:, fb], pos[:, ib], res.point_b)
            jd = np.einsum("bpi,bpin->bpn", res.normal, jpb - jpa)
        else:
            jd = np.zeros(res.distance.shape + (n,))
        return CollisionResult(
            distances=res.distance.reshape(batch_shape + (len(self.pairs),)),
            jacobians=jd.reshape(batch_shape + (len(self.pairs), n)),
            pair_names=self.pair_names,
            units=["m"] * len(self.pairs),
        )
