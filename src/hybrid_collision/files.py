"""Writing files and digesting their content: the one way every module saves something.

A file is written to a temporary beside its target and renamed over the target only once it is
complete (:func:`atomic_output`), so an interrupted or failed write — an exception, Ctrl-C, a
full disk, a killed process — leaves any previous file as it was. Written files get mode
``0o666 & ~umask``, as with ``open(path, "w")``.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import secrets
from pathlib import Path
from typing import Any, Iterator

import numpy as np

#: Characters of the target's name kept in its temporary's name (file names are ≤ 255 bytes).
_NAME_KEEP = 100


def _temporary_name(path: Path, suffix: str) -> Path:
    """A fresh name beside ``path``: ``.<name>.<64 random bits>.tmp<suffix>``."""
    return path.with_name(f".{path.name[:_NAME_KEEP]}.{secrets.token_hex(8)}.tmp{suffix}")


def _flush_to_disk(path: Path) -> None:
    fd = os.open(path, os.O_RDWR if os.name == "nt" else os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_output(path, suffix: str = "") -> Iterator[Path]:
    """Yield a new temporary path beside ``path`` (ending in ``suffix``) for the block to write;
    when the block succeeds the temporary replaces ``path``, on any exception (KeyboardInterrupt
    included) it is removed and ``path`` is left untouched. The folder must exist."""
    path = Path(path)
    tmp: Path | None = _temporary_name(path, suffix)
    try:  # created inside the try: an interruption right after creating it still removes it
        try:
            # the kernel applies the umask to 0o666, as for any new file
            os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
        except FileExistsError:  # the random name is taken: not ours to remove
            tmp = None
            raise
        yield tmp
        _flush_to_disk(tmp)
        os.replace(tmp, path)
    except BaseException:
        if tmp is not None:
            tmp.unlink(missing_ok=True)
        raise


def atomic_write_bytes(path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (:func:`atomic_output`)."""
    path = Path(path)
    with atomic_output(path) as tmp:
        tmp.write_bytes(data)
    return path


def atomic_write_text(path, text: str, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically, encoded as ``encoding``."""
    return atomic_write_bytes(path, text.encode(encoding))


def save_figure(fig, path, **savefig_options) -> Path:
    """``fig.savefig`` to ``path`` atomically; the format is ``format=`` if given, else ``path``'s
    suffix, else matplotlib's default (``savefig.format``), as with ``savefig`` itself."""
    path = Path(path)
    fmt = savefig_options.pop("format", None) or path.suffix[1:] or None
    if fmt is None:
        import matplotlib

        fmt = matplotlib.rcParams["savefig.format"]
    with atomic_output(path, suffix=path.suffix) as tmp:
        fig.savefig(tmp, format=fmt, **savefig_options)
    return path


def state_digest(meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> str:
    """SHA-256 of the canonical JSON of ``meta`` (without ``sha256``) and every array (name,
    dtype, shape, bytes), as stored in the package's ``.npz`` files."""
    h = hashlib.sha256()
    body = {k: v for k, v in meta.items() if k != "sha256"}
    h.update(json.dumps(body, sort_keys=True, allow_nan=False).encode())
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name}|{a.dtype.str}|{a.shape}|".encode())
        h.update(a.tobytes())
    return h.hexdigest()
