"""Ground truth: exact mesh collision and distance between two bodies (coal through Pinocchio).

The oracle answers for batches of subspace configurations qR (N, k); every other joint is held
at the pair's ``q_rest``. One *oracle call* = one configuration checked. A batch checked in this
process runs on Pinocchio's threads, one per core the process may use (the calibration's searches
and bisections: many small batches near contact, where a check is slowest). With ``jobs > 1`` or a
Dask ``scheduler`` (:mod:`hybrid_collision.parallel`) a batch of two chunks or more is cut into
fixed-size chunks, spread over worker processes (one thread each) and put back in order. The answer
(and the call count) depends on none of these.
"""

from __future__ import annotations

import json
import threading
import uuid

import numpy as np
import pinocchio as pin

from hybrid_collision.batching import available_cores
from hybrid_collision.errors import InputError
from hybrid_collision.jointspace.pair import JointSpacePair
from hybrid_collision.parallel import map_ordered, scheduler_address
from hybrid_collision.robot import load_robot_from_source
from hybrid_collision.validation import positive_int

#: Configurations per chunk sent to a worker (fixed: results never depend on ``jobs``).
CHUNK_SIZE = 4096
#: Fewest configurations per thread worth Pinocchio's threads (a parallel region costs ~10 µs).
MIN_CONFIGS_PER_THREAD = 16


class _LocalOracle:
    """Pinocchio/coal state for one process: a geometry model holding only the A×B pairs, checked
    on ``threads`` threads."""

    def __init__(self, pair: JointSpacePair, threads: int = 1):
        robot = pair.robot
        self.pair = pair
        self.model = robot.model
        self.data = self.model.createData()
        source = robot.collision_model
        geom = pin.GeometryModel()
        local = {}
        for gid in pair.geometry_ids_a + pair.geometry_ids_b:
            local[gid] = geom.addGeometryObject(source.geometryObjects[gid])
        for a in pair.geometry_ids_a:
            for b in pair.geometry_ids_b:
                geom.addCollisionPair(pin.CollisionPair(local[a], local[b]))
        self.geom = geom
        self.geom_data = pin.GeometryData(geom)
        self.threads = positive_int(threads, "threads")
        self.pool = pin.GeometryPool(self.model, geom, self.threads) if hasattr(pin, "GeometryPool") else None

    def in_collision(self, qr: np.ndarray) -> np.ndarray:
        q = self.pair.full_q(qr)
        if q.shape[0] == 0:
            return np.zeros(0, dtype=bool)
        if self.pool is not None:
            threads = max(1, min(self.threads, q.shape[0] // MIN_CONFIGS_PER_THREAD))
            out = pin.computeCollisionsInParallel(threads, self.pool, np.asfortranarray(q.T), True)
            return np.asarray(out, dtype=bool).copy()
        return np.array(
            [pin.computeCollisions(self.model, self.data, self.geom, self.geom_data, qi, True) for qi in q],
            dtype=bool,
        )

    def distance(self, qr: np.ndarray) -> np.ndarray:
        q = self.pair.full_q(qr)
        out = np.empty(q.shape[0])
        for i, qi in enumerate(q):
            pin.computeDistances(self.model, self.data, self.geom, self.geom_data, qi)
            out[i] = min(r.min_distance for r in self.geom_data.distanceResults)
        return out


# The calling process's local oracle per pair spec (shared by the copies of one CollisionOracle).
_CACHE: dict[str, _LocalOracle] = {}
# Worker processes build one per pair spec and thread and keep it for the next chunks (a Dask worker
# may run several tasks at once in threads; Pinocchio's data and coal's results are not shared).
_THREAD_CACHE = threading.local()


def _rebuild_pair(spec: dict, robot) -> JointSpacePair:
    if robot is None:
        source = spec["source"]
        robot = load_robot_from_source(source)
    return JointSpacePair(
        robot=robot,
        bodies_a=spec["bodies_a"],
        bodies_b=spec["bodies_b"],
        joints=spec["joints"],
        box=np.array(spec["box"]),
        q_rest=np.array(spec["q_rest"]),
        name=spec["pair"],
    )


def _worker(key: str, spec: dict, robot, method: str, chunk: np.ndarray) -> np.ndarray:
    cache = _THREAD_CACHE.__dict__
    local = cache.get(key)
    if local is None:
        local = cache[key] = _LocalOracle(_rebuild_pair(spec, robot))
    return getattr(local, method)(chunk)


class CollisionOracle:
    """Exact mesh collision (boolean) and distance of a :class:`JointSpacePair`, batched.

    ``in_collision(qr)`` → (N,) bool, ``distance(qr)`` → (N,) metres (0 when touching or
    penetrating: coal's mesh–mesh distance). ``calls`` counts configurations checked.
    Picklable: a worker process rebuilds the robot from ``robot.source`` (or unpickles it).
    ``scheduler``: a Dask scheduler address for batches of two chunks or more (None:
    ``$HYBRID_COLLISION_SCHEDULER``, unset: local, :mod:`hybrid_collision.parallel`).
    """

    def __init__(self, pair: JointSpacePair, jobs: int = 1, chunk_size: int = CHUNK_SIZE,
                 scheduler: str | None = None):
        if not isinstance(pair, JointSpacePair):
            raise InputError(f"pair must be a JointSpacePair, got {type(pair).__name__}")
        self.jobs = positive_int(jobs, "jobs")
        self.scheduler = scheduler_address(scheduler)
        self.chunk_size = positive_int(chunk_size, "chunk_size")
        self.pair = pair
        self.calls = 0
        self.distance_calls = 0
        self.progress = None  # optional tqdm bar, advanced by the number of configurations checked
        spec = pair.describe()
        self._spec = spec
        # The robot travels to workers only when it cannot be rebuilt from its source.
        self._ship_robot = not ({"example_robot_data"} & spec["source"].keys() or "urdf" in spec["source"])
        token = uuid.uuid4().hex if self._ship_robot else ""
        self._key = json.dumps(spec, sort_keys=True) + token
        self._local = _LocalOracle(pair, available_cores())
        _CACHE.setdefault(self._key, self._local)

    def __getstate__(self):
        state = self.__dict__.copy()
        state["_local"] = None
        state["progress"] = None
        if not self._ship_robot:
            state["pair"] = None
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        if self.pair is None:
            self.pair = _rebuild_pair(self._spec, None)
        self._local = _CACHE.get(self._key) or _CACHE.setdefault(self._key, _LocalOracle(self.pair, available_cores()))

    # ------------------------------------------------------------------ batched queries
    def _run(self, method: str, qr) -> np.ndarray:
        qr = self.pair.check_qr(qr)
        n = qr.shape[0]
        chunks = [qr[i : i + self.chunk_size] for i in range(0, n, self.chunk_size)]
        parts = []
        if len(chunks) < 2 or (self.jobs == 1 and self.scheduler is None):
            results = (getattr(self._local, method)(c) for c in chunks)
        else:
            robot = self.pair.robot if self._ship_robot else None
            results = map_ordered(_worker, [(self._key, self._spec, robot, method, c) for c in chunks],
                                  jobs=self.jobs, scheduler=self.scheduler)
        for c, part in zip(chunks, results):
            parts.append(part)
            if self.progress is not None:
                self.progress.update(len(c))
        if not parts:
            return np.zeros(0, dtype=bool if method == "in_collision" else float)
        return np.concatenate(parts)

    def in_collision(self, qr) -> np.ndarray:
        """(N, k) subspace configurations → (N,) True where some A×B geometry pair collides."""
        out = self._run("in_collision", qr)
        self.calls += out.shape[0]
        return out

    def distance(self, qr) -> np.ndarray:
        """(N, k) → (N,) minimum mesh distance over the A×B pairs (m), 0 in contact/collision.

        An exact mesh distance per configuration, far slower than the boolean check: meant for figures and checks.
        """
        out = self._run("distance", qr)
        self.distance_calls += out.shape[0]
        return out
