"""Content-addressed cache of pipeline steps: key = config + seed + options + code version."""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, is_dataclass
from functools import lru_cache
from pathlib import Path


@lru_cache(maxsize=1)
def code_version() -> str:
    """SHA-256 of the package's own source (Python, TOML) — any code change invalidates caches."""
    root = Path(__file__).parent
    h = hashlib.sha256()
    for path in sorted(root.rglob("*")):
        if path.suffix in (".py", ".toml") and "__pycache__" not in path.parts:
            h.update(str(path.relative_to(root)).encode())
            h.update(path.read_bytes())
    return h.hexdigest()[:16]


def _plain(value):
    if is_dataclass(value):
        return _plain(asdict(value))
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def cache_key(step: str, **parts) -> str:
    """A short hex key for one step, from everything its result depends on."""
    payload = {"step": step, "code": code_version(), **{k: _plain(v) for k, v in parts.items()}}
    blob = json.dumps(payload, sort_keys=True, default=str).encode()
    return f"{step}-{hashlib.sha256(blob).hexdigest()[:20]}"
