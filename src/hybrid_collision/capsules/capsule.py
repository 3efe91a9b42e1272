"""The capsule: a segment inflated by a radius (paper eq. 1), expressed in a body's link frame."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hybrid_collision.errors import InputError
from hybrid_collision.validation import as_finite_array


#: No capsule of a robot reaches a kilometre from its link frame; larger values are a unit or file error.
SIZE_BOUND = 1e3


@dataclass(frozen=True, eq=False)
class Capsule:
    """``{p : d(p, [a, b]) ≤ radius}`` (eq. 1). ``a``, ``b`` (3,) endpoints in the link frame (m)."""

    a: np.ndarray
    b: np.ndarray
    radius: float

    def __post_init__(self) -> None:
        a = as_finite_array(self.a, "capsule endpoint a", 3)
        b = as_finite_array(self.b, "capsule endpoint b", 3)
        if a.shape != (3,) or b.shape != (3,):
            raise InputError(f"capsule endpoints must have shape (3,), got a {a.shape}, b {b.shape}")
        try:
            radius = float(self.radius)
        except (TypeError, ValueError):
            raise InputError(f"capsule radius must be a number, got {self.radius!r}") from None
        if not math.isfinite(radius) or radius < 0:
            raise InputError(f"capsule radius must be finite and ≥ 0, got {radius!r}")
        if radius > SIZE_BOUND or np.abs(a).max() > SIZE_BOUND or np.abs(b).max() > SIZE_BOUND:
            raise InputError(f"capsule endpoints and radius must be within ±{SIZE_BOUND:g} m of the link frame "
                             f"(got a {a.tolist()}, b {b.tolist()}, radius {radius!r}): metres, not millimetres?")
        a, b = a.copy(), b.copy()
        a.flags.writeable = False
        b.flags.writeable = False
        object.__setattr__(self, "a", a)
        object.__setattr__(self, "b", b)
        object.__setattr__(self, "radius", radius)

    @property
    def length(self) -> float:
        """Length of the generating segment ``‖b − a‖`` (m)."""
        return float(np.linalg.norm(self.b - self.a))

    @property
    def volume(self) -> float:
        """``π r² L + 4/3 π r³`` (m³)."""
        r = self.radius
        return math.pi * r * r * self.length + 4.0 / 3.0 * math.pi * r**3

    @property
    def center(self) -> np.ndarray:
        """Midpoint of the segment (3,)."""
        return 0.5 * (self.a + self.b)

    @property
    def axis(self) -> np.ndarray:
        """Unit direction from ``a`` to ``b``; ``z`` for a zero-length capsule (a sphere)."""
        v = self.b - self.a
        n = np.linalg.norm(v)
        return v / n if n > 0 else np.array([0.0, 0.0, 1.0])

    def frame(self) -> tuple[np.ndarray, np.ndarray]:
        """Placement of the capsule's own frame in the link frame (paper §II.B): rotation (3, 3)
        whose z column is :attr:`axis`, translation = :attr:`center`. In that frame the capsule is
        centred at the origin along z with half-length ``length / 2`` (coal's ``Capsule``)."""
        z = self.axis
        helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        x = np.cross(helper, z)
        x /= np.linalg.norm(x)
        y = np.cross(z, x)
        return np.column_stack([x, y, z]), self.center

    def to_dict(self) -> dict:
        """JSON-ready: ``{"a": [...], "b": [...], "radius": r}``."""
        return {"a": self.a.tolist(), "b": self.b.tolist(), "radius": self.radius}

    @classmethod
    def from_dict(cls, data: dict) -> "Capsule":
        unknown = set(data) - {"a", "b", "radius"}
        missing = {"a", "b", "radius"} - set(data)
        if unknown or missing:
            raise InputError(
                f"a capsule needs exactly the keys a, b, radius; "
                f"missing {sorted(missing)}, unknown {sorted(unknown)}"
            )
        return cls(a=data["a"], b=data["b"], radius=data["radius"])

    def __repr__(self) -> str:
        a = np.array2string(self.a, precision=5, separator=", ")
        b = np.array2string(self.b, precision=5, separator=", ")
        return f"Capsule(a={a}, b={b}, radius={self.radius:.6g})"
