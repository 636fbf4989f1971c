"""An on-disk cache of precomputed arrays, keyed by everything they are computed from.

A model that is expensive to set up (the symbolic vortex lattice: influence build, factorisation and
the quadratic forms of its coefficients) stores its precomputed arrays under a key that hashes

* the inputs, field by field (NumPy arrays by dtype, shape and bytes; dataclasses, sequences and
  mappings recursively; numbers by their exact ``repr``),
* the trimopt version and the source text of the modules that compute them (any change to that
  code is a new key), and :data:`CACHE_FORMAT`.

So a cached entry is never stale: a changed model, Mach number, control set or code simply misses.
The arrays are stored bit for bit (``.npy`` in an uncompressed ``.npz``): a run from the cache gives
the same numbers as a run without it.

Where: ``$TRIMOPT_CACHE_DIR``, else ``$XDG_CACHE_HOME/trimopt``, else ``~/.cache/trimopt``;
``TRIMOPT_CACHE_DIR=off`` (or ``0``, ``none``, empty) switches the cache off. Entries are written
atomically (a temporary file renamed into place), so concurrent runs never read half a file; when the
folder holds more than :data:`MAX_BYTES`, the least recently used entries are removed. A cache that
cannot be written (read-only home, full disk) is skipped without a word: it only saves time.
"""

from __future__ import annotations

import dataclasses
import enum
import hashlib
import os
import tempfile
from pathlib import Path

import numpy as np

from trimopt import __version__

#: Bumped when the layout of the stored entries changes.
CACHE_FORMAT = 1
#: Size above which the least recently used entries are removed [bytes].
MAX_BYTES = 512 * 2**20
_OFF = ("", "0", "off", "none", "false", "no")
_SOURCE_HASHES: dict[tuple[str, ...], str] = {}


def cache_dir() -> Path | None:
    """The cache folder, or None when the cache is switched off (``TRIMOPT_CACHE_DIR``)."""
    env = os.environ.get("TRIMOPT_CACHE_DIR")
    if env is not None:
        return None if env.strip().lower() in _OFF else Path(env).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "trimopt"


def _feed(h, obj) -> None:
    """Hash ``obj`` into ``h`` by type and value (see the module docstring)."""
    if obj is None or isinstance(obj, (bool, int, float, complex, str, bytes)):
        h.update(f"{type(obj).__name__}:{obj!r};".encode())
    elif isinstance(obj, np.ndarray):
        a = np.ascontiguousarray(obj)
        h.update(f"ndarray:{a.dtype.str}:{a.shape};".encode())
        if a.dtype.hasobject:
            for item in a.ravel():
                _feed(h, item)
        else:
            h.update(a.tobytes())
    elif isinstance(obj, np.generic):
        _feed(h, obj.item())
    elif isinstance(obj, enum.Enum):
        h.update(f"enum:{type(obj).__qualname__}.{obj.name};".encode())
    elif dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        h.update(f"dataclass:{type(obj).__module__}.{type(obj).__qualname__}(".encode())
        for f in dataclasses.fields(obj):
            if f.metadata.get("derived"):  # computed from the other fields on construction
                continue
            h.update(f"{f.name}=".encode())
            _feed(h, getattr(obj, f.name))
        h.update(b");")
    elif isinstance(obj, (list, tuple)):
        h.update(f"{type(obj).__name__}[{len(obj)}](".encode())
        for item in obj:
            _feed(h, item)
        h.update(b");")
    elif isinstance(obj, dict):
        h.update(f"dict[{len(obj)}](".encode())
        for k in sorted(obj, key=repr):
            _feed(h, k)
            _feed(h, obj[k])
        h.update(b");")
    else:  # an object of another kind: its attributes, as a dataclass's fields
        h.update(f"object:{type(obj).__module__}.{type(obj).__qualname__}(".encode())
        _feed(h, dict(vars(obj)) if hasattr(obj, "__dict__") else repr(obj))
        h.update(b");")


def source_hash(*modules) -> str:
    """SHA-256 of the source text of ``modules`` (module objects), computed once per process."""
    files = tuple(sorted(str(Path(m.__file__).resolve()) for m in modules))
    if files not in _SOURCE_HASHES:
        h = hashlib.sha256()
        for f in files:
            h.update(f.encode() + b"\0" + Path(f).read_bytes() + b"\0")
        _SOURCE_HASHES[files] = h.hexdigest()
    return _SOURCE_HASHES[files]


def fingerprint(kind: str, code: str, *parts) -> str:
    """The key of an entry of ``kind`` computed by code with :func:`source_hash` ``code`` from ``parts``."""
    h = hashlib.sha256()
    _feed(h, (CACHE_FORMAT, __version__, kind, code))
    for part in parts:
        _feed(h, part)
    return f"{kind}-{h.hexdigest()[:40]}"


def load(key: str) -> dict[str, np.ndarray] | None:
    """The arrays stored under ``key``, or None (not cached, cache off or unreadable)."""
    folder = cache_dir()
    if folder is None:
        return None
    path = folder / f"{key}.npz"
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {name: data[name] for name in data.files}
    except (OSError, ValueError):
        return None
    try:
        os.utime(path)  # least recently *used* is what the clean-up removes first
    except OSError:  # a read-only cache still serves
        pass
    return arrays


def store(key: str, arrays: dict[str, np.ndarray]) -> bool:
    """Store ``arrays`` under ``key`` (atomically); False when the cache is off or cannot be written."""
    folder = cache_dir()
    if folder is None:
        return False
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{key}.", suffix=".tmp")
        try:
            with os.fdopen(fd, "wb") as f:
                np.savez(f, **{name: np.asarray(a) for name, a in arrays.items()})
            os.replace(tmp, folder / f"{key}.npz")
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        _trim(folder)
    except OSError:
        return False
    return True


def _trim(folder: Path) -> None:
    """Remove the least recently used entries while the folder holds more than :data:`MAX_BYTES`."""
    entries = []
    for p in folder.glob("*.npz"):
        try:
            st = p.stat()
        except OSError:
            continue
        entries.append((st.st_mtime, st.st_size, p))
    total = sum(size for _, size, _ in entries)
    for _, size, p in sorted(entries, key=lambda e: e[0]):
        if total <= MAX_BYTES:
            break
        p.unlink(missing_ok=True)
        total -= size


__all__ = ["CACHE_FORMAT", "MAX_BYTES", "cache_dir", "fingerprint", "load", "source_hash", "store"]
