"""A per-user cache of compiled model kernels: each model's C is generated and compiled once, keyed
by the model's content, and found there by every later call and process.

Where: ``cache_dir`` if given, else ``$HYBRID_COLLISION_CACHE``, else ``$XDG_CACHE_HOME/hybrid-collision``
(``~/.cache/hybrid-collision``). One folder per key holds the sources, the library and a manifest
with the library's SHA-256; a folder is built under a temporary name and renamed into place
(atomic), so processes building the same model at once all succeed, and a damaged or foreign
library (checksum mismatch) is rebuilt rather than loaded.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import shutil
import tempfile
import uuid
from collections.abc import Callable
from pathlib import Path

import numpy as np

from hybrid_collision.errors import HybridCollisionError, ModelFileError

#: Environment variable naming the cache folder.
CACHE_ENV = "HYBRID_COLLISION_CACHE"
#: Version of a kernel folder's layout and manifest.
KERNEL_FORMAT_VERSION = 1
_MANIFEST = "manifest.json"


def cache_root(cache_dir=None) -> Path:
    """The cache folder: ``cache_dir``, ``$HYBRID_COLLISION_CACHE``, or the user's cache folder."""
    if cache_dir is not None:
        return Path(cache_dir)
    if os.environ.get(CACHE_ENV):
        return Path(os.environ[CACHE_ENV])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "hybrid-collision"


def _discard(folder: Path) -> None:
    """Move ``folder`` out of the way (atomic), then delete it; another process may do the same."""
    aside = folder.with_name(f".stale-{folder.name}-{uuid.uuid4().hex[:8]}")
    try:
        os.rename(folder, aside)
    except FileNotFoundError:
        return
    shutil.rmtree(aside, ignore_errors=True)


def build_once(folder: Path, build: Callable[[Path], None], valid: Callable[[Path], bool]) -> Path:
    """``folder`` if ``valid`` says it is complete; else ``build(tmp)`` into a fresh temporary sibling
    and rename it to ``folder``. A concurrent builder that renamed first wins and ours is dropped;
    an invalid folder in the way is discarded and replaced."""
    if valid(folder):
        return folder
    folder.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".build-{folder.name}-", dir=folder.parent))
    try:
        build(tmp)
        for _ in range(5):
            try:
                os.rename(tmp, folder)
                return folder
            except OSError:
                if valid(folder):
                    return folder
                _discard(folder)
        raise HybridCollisionError(f"could not move the built kernel into {str(folder)!r}")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def robot_fingerprint(robot) -> str:
    """SHA-256 of what the generated kinematics depend on: joint types, placements and frames."""
    m = robot.model
    h = hashlib.sha256()
    for j in range(1, m.njoints):
        h.update(f"{m.names[j]}|{m.joints[j].shortname()}|{m.parents[j]}|".encode())
        if m.joints[j].shortname() == "JointModelMimic":  # whom it follows, and how
            mimic = m.joints[j].extract()
            h.update(f"{m.joints[j].idx_q}|{mimic.scaling!r}|{mimic.offset!r}|".encode())
        h.update(np.ascontiguousarray(m.jointPlacements[j].homogeneous).tobytes())
    for f in m.frames:
        h.update(f"{f.name}|{int(f.parentJoint)}|".encode())
        h.update(np.ascontiguousarray(f.placement.homogeneous).tobytes())
    return h.hexdigest()


def kernel_key(model, compiler: str, precision: str) -> str:
    """The cache key of ``model``'s compiled C: its content (the saved file's checksum), the robot's
    kinematics, this package's code version, the compiler and the build options."""
    from hybrid_collision.cache import code_version
    from hybrid_collision.codegen.build import OPT_FLAGS, STRICT_FLAGS

    payload = {
        "format": KERNEL_FORMAT_VERSION,
        "model": model.content_digest(),
        "robot": robot_fingerprint(model.robot),
        "code": code_version(),
        "compiler": compiler,
        "flags": list(STRICT_FLAGS + OPT_FLAGS),
        "precision": precision,
        "machine": platform.machine(),
    }
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()[:24]


def _kernel_valid(folder: Path) -> bool:
    try:
        manifest = json.loads((folder / _MANIFEST).read_text(encoding="utf-8"))
        library = folder / manifest["library"]
        return (manifest.get("format_version") == KERNEL_FORMAT_VERSION and library.is_file()
                and file_sha256(library) == manifest["library_sha256"])
    except (OSError, ValueError, KeyError, TypeError):
        return False


def cached_compiled_model(model, *, cache_dir=None, cc: str | None = None, precision: str = "double",
                          threads: int | None = None):
    """The :class:`~hybrid_collision.codegen.model_codegen.CompiledCollisionModel` of ``model`` from
    the cache, generated and compiled first if it is not there (raises
    :class:`~hybrid_collision.codegen.build.CompileError` when that fails)."""
    from hybrid_collision.codegen.build import find_compiler
    from hybrid_collision.codegen.model_codegen import generate_c, load_compiled
    from hybrid_collision.codegen.naming import c_prefix

    compiler = find_compiler(cc)
    key = kernel_key(model, compiler, precision)
    folder = cache_root(cache_dir) / "kernels" / f"{c_prefix(model.name)}-{key}"

    def build(tmp: Path) -> None:
        lib = generate_c(model, tmp, precision=precision, cc=compiler)
        manifest = {
            "format": "hybrid-collision-kernel", "format_version": KERNEL_FORMAT_VERSION, "key": key,
            "model": model.name, "library": lib.library_path.name,
            "library_sha256": file_sha256(lib.library_path), "description": lib.code.meta_path.name,
        }
        (tmp / _MANIFEST).write_text(json.dumps(manifest, indent=1), encoding="utf-8")

    for attempt in range(2):
        build_once(folder, build, _kernel_valid)
        manifest = json.loads((folder / _MANIFEST).read_text(encoding="utf-8"))
        try:
            return load_compiled(folder / manifest["description"], compile_missing=False, threads=threads)
        except ModelFileError:
            if attempt:
                raise
            _discard(folder)  # sources or description damaged although the library is intact
    raise AssertionError("unreachable")
