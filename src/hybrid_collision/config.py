"""Robot collision config (TOML) → validated dataclasses (docs/architecture.md, *Configs*).

Unknown keys are errors. Paths in a config file are relative to that file.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from hybrid_collision.errors import ConfigError
from hybrid_collision.robot import GEOMETRY_SOURCES
from hybrid_collision.validation import is_finite_real

CONFIG_FORMAT_VERSION = 1

#: Controller defaults (paper §V-B): legs ke 60 N/m, kv 0, d0 0.05 m; shoulders (their simulation)
#: d0 0.2 rad, ke 20 N·m/rad.
CAPSULE_DEFAULTS = {"d0": 0.05, "ke": 60.0, "kv": 0.0}
JOINT_SPACE_DEFAULTS = {"d0": 0.2, "ke": 20.0, "kv": 0.0}


@dataclass(frozen=True)
class RobotSource:
    """Where the robot comes from: an example-robot-data name, or URDF (+ SRDF, package dirs)."""

    example_robot_data: str | None = None
    urdf: str | None = None
    srdf: str | None = None
    package_dirs: tuple[str, ...] = ()
    geometry: str = "urdf"  # example-robot-data: "urdf" (the URDF's own geometry) or "loader"

    def load(self):
        from hybrid_collision.robot import load_robot

        if self.example_robot_data is not None:
            return load_robot(self.example_robot_data, geometry=self.geometry)
        return load_robot(urdf=self.urdf, srdf=self.srdf, package_dirs=list(self.package_dirs) or None)


@dataclass(frozen=True)
class Gains:
    """Safety-controller parameters of one pair (eq. 9): threshold d0, stiffness ke, damping kv."""

    d0: float
    ke: float
    kv: float


@dataclass(frozen=True)
class ExplicitCapsule:
    """A capsule given in the config: segment endpoints in the body's link frame, radius (m)."""

    a: tuple[float, float, float]
    b: tuple[float, float, float]
    radius: float


@dataclass(frozen=True)
class BodyCapsulesConfig:
    """A ``[capsules.<body>]`` entry: the body's capsules given explicitly (one table, or a list
    of tables ``[[capsules.<body>]]``), or ``count`` capsules fitted to its meshes."""

    explicit: tuple[ExplicitCapsule, ...] = ()
    count: int | None = None


@dataclass(frozen=True)
class CapsulePairConfig:
    """A far pair modelled by two capsules."""

    body_a: str
    body_b: str
    gains: Gains

    @property
    def name(self) -> str:
        return f"{self.body_a}:{self.body_b}"


@dataclass(frozen=True)
class ApproximatorConfig:
    """Which approximator fits the joint-space distance of a pair, and its options."""

    method: str = "mlp"
    options: dict = field(default_factory=dict)


@dataclass(frozen=True)
class JointSpacePairConfig:
    """A close pair modelled by a learned joint-space distance (paper §III)."""

    name: str
    bodies_a: tuple[str, ...]
    bodies_b: tuple[str, ...]
    joints: tuple[str, ...]
    box: tuple[tuple[float, float], ...] | None  # None: from the joint limits (jointspace.pair.default_box_side)
    q_rest: dict
    n_random: int
    n_surface: int
    grid: int
    tolerance: float
    approximator: ApproximatorConfig
    gains: Gains
    mirror_of: str | None = None
    mirror_signs: tuple[float, ...] = ()
    #: Joints that move bodies A relative to B but are deliberately held at q_rest (not learned).
    fixed_joints: tuple[str, ...] = ()


@dataclass(frozen=True)
class CollisionConfig:
    """A whole robot collision config."""

    name: str
    robot: RobotSource
    capsule_pairs: tuple[CapsulePairConfig, ...]
    joint_space_pairs: tuple[JointSpacePairConfig, ...]
    capsules: dict
    torque_limit: float | None
    path: str | None = None

    @property
    def pair_names(self) -> list[str]:
        return [p.name for p in self.capsule_pairs] + [p.name for p in self.joint_space_pairs]

    def joint_space_pair(self, name: str) -> JointSpacePairConfig:
        for pair in self.joint_space_pairs:
            if pair.name == name:
                return pair
        known = ", ".join(p.name for p in self.joint_space_pairs) or "(none)"
        raise ConfigError(f"config {self.name!r} has no joint-space pair {name!r}; known: {known}")


# ----------------------------------------------------------------------------------------------
# parsing helpers


def _reject_unknown(table: dict, known: set[str], where: str) -> None:
    unknown = sorted(set(table) - known)
    if unknown:
        raise ConfigError(
            f"unknown key(s) {', '.join(repr(k) for k in unknown)} in {where}; "
            f"allowed keys: {', '.join(sorted(known))}"
        )


def _get(table: dict, key: str, kind, where: str, default=None, required: bool = False):
    if key not in table:
        if required:
            raise ConfigError(f"missing required key {key!r} in {where}")
        return default
    value = table[key]
    kinds = kind if isinstance(kind, tuple) else (kind,)
    if float in kinds and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    if not isinstance(value, kinds) or (isinstance(value, bool) and bool not in kinds):
        names = " or ".join(k.__name__ for k in kinds)
        raise ConfigError(f"{where}.{key} must be {names}, got {value!r}")
    if isinstance(value, float) and not math.isfinite(value):
        raise ConfigError(f"{where}.{key} must be finite, got {value!r}")
    return value


def _vector(value, n: int, where: str) -> tuple[float, ...]:
    if not isinstance(value, list) or len(value) != n or not all(is_finite_real(x) for x in value):
        raise ConfigError(f"{where} must be a list of {n} finite numbers, got {value!r}")
    return tuple(float(x) for x in value)


#: Why a negative gain is refused, per key.
_NEGATIVE_GAIN = {
    "d0": "the safety torque acts only where the distance is below d0, so a negative d0 switches the pair "
          "off until the bodies already overlap",
    "ke": "a negative stiffness pulls the bodies into collision",
    "kv": "a negative damping accelerates the approach",
}


def _gains(table: dict, defaults: dict, where: str) -> Gains:
    values = {k: _get(table, k, float, where, default=v) for k, v in defaults.items()}
    default = "built-in" if where.startswith("[controller") else "[controller] table's"
    for key, value in values.items():
        if value < 0:
            raise ConfigError(f"{where}.{key} must be ≥ 0, got {value}: {_NEGATIVE_GAIN[key]}; "
                              f"give {key} ≥ 0 (or leave it out for the {default} default)")
    return Gains(**values)


def _robot_source(table: dict, base: Path | None) -> RobotSource:
    where = "[robot]"
    _reject_unknown(table, {"example_robot_data", "urdf", "srdf", "package_dirs", "geometry"}, where)
    erd = _get(table, "example_robot_data", str, where)
    urdf = _get(table, "urdf", str, where)
    if (erd is None) == (urdf is None):
        raise ConfigError("[robot] needs exactly one of example_robot_data = NAME or urdf = PATH")
    geometry = _get(table, "geometry", str, where, default="urdf")
    if geometry not in GEOMETRY_SOURCES:
        raise ConfigError(f'[robot].geometry must be "urdf" (the URDF\'s own collision geometry) or "loader" '
                          f"(example-robot-data's, checked against the URDF), got {geometry!r}")
    if geometry != "urdf" and erd is None:
        raise ConfigError('[robot].geometry = "loader" applies to example_robot_data robots only; '
                          "a URDF robot's geometry is its URDF's")

    def resolve(p: str | None) -> str | None:
        if p is None:
            return None
        path = Path(p)
        return str(path if path.is_absolute() or base is None else base / path)

    dirs = _get(table, "package_dirs", list, where, default=[])
    if not all(isinstance(d, str) for d in dirs):
        raise ConfigError(f"[robot].package_dirs must be a list of paths, got {dirs!r}")
    return RobotSource(
        example_robot_data=erd,
        urdf=resolve(urdf),
        srdf=resolve(_get(table, "srdf", str, where)),
        package_dirs=tuple(resolve(d) for d in dirs),
        geometry=geometry,
    )


def _capsule_pairs(items: list, defaults: Gains) -> tuple[CapsulePairConfig, ...]:
    pairs = []
    for i, item in enumerate(items):
        where = f"[[capsule_pairs]] #{i + 1}"
        if not isinstance(item, dict):
            raise ConfigError(f"{where} must be a table with keys a, b")
        _reject_unknown(item, {"a", "b", "d0", "ke", "kv"}, where)
        a = _get(item, "a", str, where, required=True)
        b = _get(item, "b", str, where, required=True)
        if a == b:
            raise ConfigError(f"{where}: a body cannot collide with itself ({a!r})")
        pairs.append(CapsulePairConfig(a, b, _gains(item, vars(defaults), f"{where} ({a}:{b})")))
    return tuple(pairs)


def _explicit_capsule(item: dict, where: str, known: frozenset = frozenset({"a", "b", "radius"})) -> ExplicitCapsule:
    _reject_unknown(item, set(known), where)
    radius = _get(item, "radius", float, where, required=True)
    if radius < 0:
        raise ConfigError(f"{where}.radius must be ≥ 0, got {radius}")
    return ExplicitCapsule(
        _vector(_get(item, "a", list, where, required=True), 3, f"{where}.a"),
        _vector(_get(item, "b", list, where, required=True), 3, f"{where}.b"),
        radius,
    )


def _explicit_capsules(table: dict) -> dict[str, BodyCapsulesConfig]:
    """``[capsules.<body>]``: ``a, b, radius`` (one explicit capsule), ``count = k`` (k capsules
    fitted to the meshes), or ``[[capsules.<body>]]`` tables (several explicit capsules)."""
    from hybrid_collision.capsules.fit import MAX_CAPSULES_PER_BODY

    out = {}
    for body, item in table.items():
        where = f"[capsules.{body}]"
        if isinstance(item, list):
            if not 1 <= len(item) <= MAX_CAPSULES_PER_BODY or not all(isinstance(c, dict) for c in item):
                raise ConfigError(f"[[capsules.{body}]] must be 1 to {MAX_CAPSULES_PER_BODY} tables with keys "
                                  f"a, b, radius, got {item!r}")
            out[body] = BodyCapsulesConfig(explicit=tuple(
                _explicit_capsule(c, f"[[capsules.{body}]] #{i + 1}") for i, c in enumerate(item)))
            continue
        if not isinstance(item, dict):
            raise ConfigError(f"{where} must be a table with keys a, b, radius (one explicit capsule) or "
                              "count (capsules fitted to the meshes)")
        if "count" in item:
            _reject_unknown(item, {"count"}, f"{where} (with count, the capsules are fitted: no a, b, radius)")
            count = item["count"]
            if isinstance(count, bool) or not isinstance(count, int) or not 1 <= count <= MAX_CAPSULES_PER_BODY:
                raise ConfigError(f"{where}.count must be a whole number from 1 to {MAX_CAPSULES_PER_BODY} (the "
                                  f"capsules fitted to the body), got {count!r}; write e.g. count = 2")
            out[body] = BodyCapsulesConfig(count=count)
            continue
        out[body] = BodyCapsulesConfig(explicit=(_explicit_capsule(item, where, frozenset({"a", "b", "radius", "count"})),))
    return out


_JOINT_SPACE_KEYS = {
    "name", "bodies_a", "bodies_b", "joints", "box", "q_rest", "n_random", "n_surface", "grid",
    "tolerance", "approximator", "d0", "ke", "kv", "mirror_of", "mirror_signs", "fixed_joints",
}


def _names(item: dict, key: str, where: str, required: bool = True) -> tuple[str, ...]:
    value = _get(item, key, list, where, default=[], required=required)
    if (required and not value) or not all(isinstance(v, str) for v in value):
        raise ConfigError(f"{where}.{key} must be a non-empty list of names, got {value!r}")
    twice = sorted({v for v in value if value.count(v) > 1})
    if twice:
        raise ConfigError(f"{where}.{key} lists {', '.join(repr(v) for v in twice)} twice; list each once")
    return tuple(value)


def _joint_space_pairs(items: list, defaults: Gains) -> tuple[JointSpacePairConfig, ...]:
    pairs = []
    for i, item in enumerate(items):
        where = f"[[joint_space_pairs]] #{i + 1}"
        if not isinstance(item, dict):
            raise ConfigError(f"{where} must be a table")
        _reject_unknown(item, _JOINT_SPACE_KEYS, where)
        bodies_a = _names(item, "bodies_a", where)
        bodies_b = _names(item, "bodies_b", where)
        joints = _names(item, "joints", where)
        if len(joints) not in (1, 2, 3):
            raise ConfigError(f"{where}.joints must name 1, 2 or 3 joints (the subspace qR), got {list(joints)}")
        name = _get(item, "name", str, where, default=f"{'+'.join(bodies_a)}:{'+'.join(bodies_b)}")
        where = f"{where} ({name!r})"
        box_raw = _get(item, "box", list, where)
        box = None
        if box_raw is not None:
            if len(box_raw) != len(joints):
                raise ConfigError(f"{where}.box needs one [low, high] per joint ({len(joints)}), got {box_raw!r}")
            box = tuple(_vector(b, 2, f"{where}.box[{j}]") for j, b in enumerate(box_raw))
            for j, (lo, hi) in enumerate(box):
                if not lo < hi:
                    raise ConfigError(f"{where}.box[{j}] must have low < high, got {[lo, hi]}")
        q_rest = _get(item, "q_rest", dict, where, default={})
        for joint, value in q_rest.items():
            if not is_finite_real(value):
                raise ConfigError(f"{where}.q_rest.{joint} must be a finite number, got {value!r}")
            if joint in joints:
                raise ConfigError(f"{where}.q_rest.{joint}: {joint!r} is one of the pair's joints, sampled over "
                                  "its box, so a rest value would be ignored; remove it from q_rest")
        fixed_joints = _names(item, "fixed_joints", where, required=False)
        learned_and_fixed = [j for j in fixed_joints if j in joints]
        if learned_and_fixed:
            raise ConfigError(f"{where}: {', '.join(repr(j) for j in learned_and_fixed)} in both joints and "
                              "fixed_joints; a joint is either learned (joints) or held at q_rest (fixed_joints)")
        approx_table = _get(item, "approximator", dict, where, default={})
        approx_table = dict(approx_table)
        one_joint = len(joints) == 1
        method = approx_table.pop("method", "interval" if one_joint else "mlp")
        if method not in ("mlp", "svr", "fourier", "interval"):
            raise ConfigError(f"{where}.approximator.method must be mlp, svr, fourier or interval, got {method!r}")
        if one_joint != (method == "interval"):
            raise ConfigError(f"{where}.approximator.method {method!r} with {len(joints)} joint(s): a pair of one joint "
                              "takes the exact 'interval' distance (leave method out), 2 or 3 joints take mlp, svr "
                              "or fourier")
        if method == "interval" and approx_table:
            raise ConfigError(f"{where}.approximator: the 'interval' method has no options, got "
                              f"{', '.join(sorted(approx_table))}; remove them")
        if "recipe" in approx_table:
            from hybrid_collision.training.recipes import get_recipe

            get_recipe(approx_table["recipe"], method, f"{where}.approximator")
        if "calibration" in approx_table:
            from hybrid_collision.training.calibration import CalibrationSettings

            CalibrationSettings.from_dict(approx_table["calibration"], f"{where}.approximator.calibration")
        mirror_of = _get(item, "mirror_of", str, where)
        signs = _get(item, "mirror_signs", list, where, default=[])
        if mirror_of is not None and len(signs) != len(joints):
            raise ConfigError(f"{where}: mirror_of needs mirror_signs with one ±1 per joint")
        if any(s not in (1, -1) for s in signs):
            raise ConfigError(f"{where}.mirror_signs must be a list of 1 or -1, got {signs!r}")
        n_random = _get(item, "n_random", int, where, default=2_000 if one_joint else 20_000)
        n_surface = _get(item, "n_surface", int, where, default=200 if one_joint else 4_000)
        grid = _get(item, "grid", int, where, default={1: 2000, 2: 200}.get(len(joints), 100))
        for key, value in (("n_random", n_random), ("n_surface", n_surface), ("grid", grid)):
            if value <= 0:
                raise ConfigError(f"{where}.{key} must be a positive integer, got {value}")
        tolerance = _get(item, "tolerance", float, where, default=1e-3)
        if tolerance <= 0:
            raise ConfigError(f"{where}.tolerance must be > 0 (radians), got {tolerance}")
        pairs.append(
            JointSpacePairConfig(
                name=name,
                bodies_a=bodies_a,
                bodies_b=bodies_b,
                joints=joints,
                box=box,
                q_rest={k: float(v) for k, v in q_rest.items()},
                n_random=n_random,
                n_surface=n_surface,
                grid=grid,
                tolerance=tolerance,
                approximator=ApproximatorConfig(method, approx_table),
                gains=_gains(item, vars(defaults), where),
                mirror_of=mirror_of,
                mirror_signs=tuple(float(s) for s in signs),
                fixed_joints=fixed_joints,
            )
        )
    _check_mirrors(pairs)
    return tuple(pairs)


def _check_mirrors(pairs: list[JointSpacePairConfig]) -> None:
    """Every ``mirror_of`` names another pair of the config, one trained itself (not a mirror), on
    as many joints."""
    by_name = {p.name: p for p in pairs}
    for p in pairs:
        if p.mirror_of is None:
            continue
        where = f"joint-space pair {p.name!r}: mirror_of"
        source = by_name.get(p.mirror_of)
        if p.mirror_of == p.name:
            raise ConfigError(f"{where} names the pair itself; name the pair whose approximator it reuses, "
                              "or drop mirror_of and mirror_signs to train it")
        if source is None:
            raise ConfigError(f"{where} {p.mirror_of!r} is not a pair of this config")
        if source.mirror_of is not None:
            raise ConfigError(f"{where} {p.mirror_of!r} is itself a mirror (of {source.mirror_of!r}); "
                              f"name {source.mirror_of!r} directly, with the product of both mirror_signs")
        if len(source.joints) != len(p.joints):
            raise ConfigError(f"{where} {p.mirror_of!r} has {len(source.joints)} joints, this pair "
                              f"{len(p.joints)}; a mirror needs as many")


def _check_unique_pairs(capsule_pairs, joint_pairs) -> None:
    """No two pairs check the same bodies: neither A:B twice nor A:B and B:A (capsule or joint-space)."""
    seen: dict[frozenset, tuple[str, tuple]] = {}
    entries = [(f"capsule pair {p.name!r} ([[capsule_pairs]] #{i + 1})", (frozenset([p.body_a]), frozenset([p.body_b])))
               for i, p in enumerate(capsule_pairs)]
    entries += [(f"joint-space pair {p.name!r} ([[joint_space_pairs]] #{i + 1})",
                 (frozenset(p.bodies_a), frozenset(p.bodies_b))) for i, p in enumerate(joint_pairs)]
    for label, sides in entries:
        key = frozenset(sides)
        if key in seen:
            first, first_sides = seen[key]
            how = "twice" if first_sides == sides else "in both orders (A:B and B:A)"
            raise ConfigError(f"{first} and {label} are the same pair of bodies, listed {how}; keep one of them")
        seen[key] = (label, sides)


def parse_config(data: dict, *, base: Path | None = None, path: str | None = None) -> CollisionConfig:
    """Validate a parsed TOML document into a :class:`CollisionConfig`."""
    _reject_unknown(
        data,
        {"format_version", "name", "robot", "controller", "capsule_pairs", "capsules", "joint_space_pairs"},
        "the config's top level",
    )
    version = _get(data, "format_version", int, "config", default=CONFIG_FORMAT_VERSION)
    if version != CONFIG_FORMAT_VERSION:
        raise ConfigError(
            f"config format_version {version} is not supported (this is version {CONFIG_FORMAT_VERSION})"
        )
    name = _get(data, "name", str, "config", required=True)
    robot = _robot_source(_get(data, "robot", dict, "config", required=True), base)
    controller = _get(data, "controller", dict, "config", default={})
    _reject_unknown(controller, {"torque_limit", "capsule", "joint_space"}, "[controller]")
    capsule_defaults = _get(controller, "capsule", dict, "[controller]", default={})
    joint_defaults = _get(controller, "joint_space", dict, "[controller]", default={})
    _reject_unknown(capsule_defaults, set(CAPSULE_DEFAULTS), "[controller.capsule]")
    _reject_unknown(joint_defaults, set(JOINT_SPACE_DEFAULTS), "[controller.joint_space]")
    torque_limit = _get(controller, "torque_limit", float, "[controller]")
    if torque_limit is not None and torque_limit <= 0:
        raise ConfigError(f"[controller].torque_limit must be > 0 (N·m), got {torque_limit}")
    capsule_pairs = _capsule_pairs(
        _get(data, "capsule_pairs", list, "config", default=[]),
        _gains(capsule_defaults, CAPSULE_DEFAULTS, "[controller.capsule]"),
    )
    joint_pairs = _joint_space_pairs(
        _get(data, "joint_space_pairs", list, "config", default=[]),
        _gains(joint_defaults, JOINT_SPACE_DEFAULTS, "[controller.joint_space]"),
    )
    _check_unique_pairs(capsule_pairs, joint_pairs)
    names = [p.name for p in capsule_pairs] + [p.name for p in joint_pairs]
    duplicated = sorted({n for n in names if names.count(n) > 1})
    if duplicated:
        raise ConfigError(f"pair(s) listed twice: {', '.join(duplicated)}")
    if not names:
        raise ConfigError("the config lists no pair: add [[capsule_pairs]] or [[joint_space_pairs]]")
    return CollisionConfig(
        name=name,
        robot=robot,
        capsule_pairs=capsule_pairs,
        joint_space_pairs=joint_pairs,
        capsules=_explicit_capsules(_get(data, "capsules", dict, "config", default={})),
        torque_limit=torque_limit,
        path=path,
    )


def builtin_configs() -> list[str]:
    """Names of the built-in robot configs."""
    folder = resources.files("hybrid_collision") / "robots"
    return sorted(p.name[: -len(".toml")] for p in folder.iterdir() if p.name.endswith(".toml"))


def load_config(name_or_path) -> CollisionConfig:
    """Load a built-in config by name (``solo12``, ``talos``, …) or a TOML file by path."""
    text_source = str(name_or_path)
    path = Path(text_source)
    if path.suffix == ".toml" or path.exists():
        if not path.is_file():
            raise ConfigError(f"config file not found: {text_source!r}")
        text, base = path.read_text(), path.resolve().parent
    else:
        if text_source not in builtin_configs():
            raise ConfigError(
                f"unknown robot config {text_source!r}: built-ins are {', '.join(builtin_configs())}, "
                "or give the path to a .toml file"
            )
        text = (resources.files("hybrid_collision") / "robots" / f"{text_source}.toml").read_text()
        base = None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"config {text_source!r} is not valid TOML: {exc}") from None
    return parse_config(data, base=base, path=str(path) if base is not None else None)


def validate_against_robot(config: CollisionConfig, robot) -> dict[str, list[str]]:
    """Check the config against the robot before any sampling: every body and joint exists; no
    capsule pair of two bodies on one joint; no pair the SRDF marks ``Adjacent``; every
    joint-space pair learns every joint moving its bodies relative to each other (or lists it in
    ``fixed_joints``) and no other; boxes and rest values within the joint limits.

    Returns, per joint-space pair, the defaults taken from the joint limits (``JointSpacePair.notes``).
    """
    from hybrid_collision.errors import InputError, RobotError
    from hybrid_collision.learning import pair_from_config

    def check_body(body: str, where: str) -> None:
        try:
            robot.body_frame_id(body)
        except RobotError as exc:
            raise ConfigError(f"{where}: {exc}") from None

    def check_adjacent(bodies_a, bodies_b, where: str) -> None:
        for a in bodies_a:
            for b in bodies_b:
                entry = robot.adjacent_entry(a, b)
                if entry is not None:
                    fix = "the pair" if len(bodies_a) == len(bodies_b) == 1 else f"{a!r} or {b!r} from its group"
                    via = "" if {a, b} == set(entry) else (f" ({a!r} and {b!r} are on their joints; a body is "
                                                           "every mesh on its joint)")
                    raise ConfigError(
                        f"{where}: the robot's SRDF marks links {entry[0]!r} and {entry[1]!r} as Adjacent "
                        f"(disable_collisions reason=\"Adjacent\"){via}: they touch by design, so the pair would "
                        f"always count as colliding; remove {fix}"
                    )

    for pair in config.capsule_pairs:
        where = f"capsule pair {pair.name!r}"
        check_body(pair.body_a, where)
        check_body(pair.body_b, where)
        joint = robot.body_joint(pair.body_a)
        if joint == robot.body_joint(pair.body_b):
            on = "the fixed base" if joint == 0 else f"joint {robot.model.names[joint]!r}"
            raise ConfigError(
                f"{where}: both bodies are rigidly attached to {on}, so they never move relative to each "
                "other (zero Jacobian) and their capsules, fitted around every mesh on that joint, always "
                "overlap; remove the pair"
            )
        check_adjacent([pair.body_a], [pair.body_b], where)
    for body in config.capsules:
        check_body(body, f"[capsules.{body}]")
    notes: dict[str, list[str]] = {}
    for pair in config.joint_space_pairs:
        where = f"joint-space pair {pair.name!r}"
        for body in pair.bodies_a + pair.bodies_b:
            check_body(body, where)
        for joint in list(pair.joints) + list(pair.q_rest) + list(pair.fixed_joints):
            try:
                robot.joint_index(joint)
            except RobotError as exc:
                raise ConfigError(f"{where}: {exc}") from None
        check_adjacent(pair.bodies_a, pair.bodies_b, where)
        _check_pair_joints(pair, robot.joints_between(pair.bodies_a, pair.bodies_b), where)
        try:
            notes[pair.name] = pair_from_config(robot, pair).notes
        except (InputError, RobotError) as exc:
            raise ConfigError(f"{where}: {exc}") from None
    return notes


def _check_pair_joints(pair: JointSpacePairConfig, moving: list[str], where: str) -> None:
    """``joints`` + ``fixed_joints`` are exactly the joints moving bodies A relative to B."""
    missing = [j for j in moving if j not in pair.joints and j not in pair.fixed_joints]
    if missing:
        names = ", ".join(repr(j) for j in missing)
        learned = [j for j in moving if j not in pair.fixed_joints]
        add = (f"add {names} to joints" if len(learned) <= 3 else
               f"{len(learned)} joints move these bodies, a pair learns at most 3: split the pair (fewer bodies "
               "per group) or model it with capsule pairs")
        raise ConfigError(
            f"{where}: the placement of bodies_a relative to bodies_b also depends on {names} (on the kinematic "
            f"path between them), missing from joints {list(pair.joints)}: collisions reached through "
            f"{names} would be missed; {add}, or, to hold {names} still on purpose, list "
            f"{'it' if len(missing) == 1 else 'them'} in fixed_joints = [...] (held at q_rest)"
        )
    for key, listed in (("joints", pair.joints), ("fixed_joints", pair.fixed_joints)):
        unrelated = [j for j in listed if j not in moving]
        if unrelated:
            raise ConfigError(
                f"{where}: {key} lists {', '.join(repr(j) for j in unrelated)}, which "
                f"{'does' if len(unrelated) == 1 else 'do'} not move bodies_a relative to bodies_b (the joints "
                f"that do: {', '.join(moving) or 'none'}); remove {'it' if len(unrelated) == 1 else 'them'} from {key}"
            )
