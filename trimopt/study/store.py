"""Resumable results store of a sweep: ``STEM.jsonl``, ``STEM.csv``, ``STEM.sweep.json``.

* ``STEM.jsonl`` — one JSON record per finished point (the full :meth:`TrimResult.to_dict` under
  ``"result"`` plus the parameter values, start and iteration counts). It is the authoritative file.
* ``STEM.csv`` — one row per point (appended as points finish, rewritten in point order when the
  store closes), derived from the JSON record (:func:`csv_row`): point index,
  parameter values, success, status, iterations, warm-start flag, the trim inputs and key outputs in SI
  plus ``_deg`` columns for angles.
* ``STEM.sweep.json`` — the plan (points, chunks, columns), the trimopt version and the SHA-256 of
  every input file the points read (case, aircraft, camber tables, AVL and external model files),
  written once, atomically. A resume whose inputs changed is refused, naming the file.
* ``STEM.lock`` — held (``flock``) while a sweep writes these results, so a second sweep on the same
  results stops at once instead of duplicating points; released when the process ends, even by
  ``kill -9``, and removed on a normal close.

Each record is appended with a single ``write`` of a complete line (JSON lines first, then CSV); the
files are ``fsync``-ed with a record whose point took :data:`SYNC_INTERVAL` or longer, with the first
record at least that long after the last ``fsync``, and when the store closes (group commit). A killed
process loses nothing written (the lines are the kernel's at once); a power loss loses only points that
each took less than the interval and were recorded within one interval after the last ``fsync``, about
one interval of solving per worker, which a resume solves again. An ``fsync`` per line took 0.5–1.4 ms
here, two per point: on the transport's 100-point VLM sweep (a point in 2–6 ms) 0.1–0.3 s of a 0.7 s
serial sweep (session 13). On resume a torn last line (no newline, or not parseable) is cut off, duplicate
points are dropped, and the CSV is rebuilt from the JSON lines, so a sweep killed at any moment resumes and
ends with every point exactly once.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
import time
import warnings
from pathlib import Path

from trimopt.errors import ModelError, TrimoptWarning

try:  # POSIX; elsewhere no lock is taken
    import fcntl
except ImportError:  # pragma: no cover
    fcntl = None  # type: ignore[assignment]

FORMAT = "trimopt-sweep/1"
#: [s] A record of a point that took this long or longer (a CFD or FE point) is ``fsync``-ed when it is
#: appended; faster points are synced in groups, with the first record appended at least this long after the
#: last ``fsync`` (and at the close).
SYNC_INTERVAL = 1.0
SUFFIXES = (".jsonl", ".csv", ".sweep.json", ".summary.json")


def result_paths(stem) -> dict[str, Path]:
    """``{"jsonl", "csv", "meta", "summary", "lock"}`` paths of a results stem."""
    stem = Path(stem)
    return {"jsonl": stem.with_name(stem.name + ".jsonl"), "csv": stem.with_name(stem.name + ".csv"),
            "meta": stem.with_name(stem.name + ".sweep.json"),
            "summary": stem.with_name(stem.name + ".summary.json"),
            "lock": stem.with_name(stem.name + ".lock")}


def file_hashes(paths) -> dict[str, str]:
    """``{resolved path: sha256 hex}`` of input files (sorted by path), for the sweep plan."""
    out = {}
    for p in sorted({str(Path(p).resolve()) for p in paths}):
        out[p] = hashlib.sha256(Path(p).read_bytes()).hexdigest()
    return out


def results_stem(output, sweep_name: str) -> Path:
    """The results stem for ``--output``: a directory (existing, or ending in ``/``) gets
    ``DIR/<sweep name>``; a path ending in one of the result suffixes loses it; else it is the stem."""
    if output is None:
        return Path("out") / sweep_name
    text = str(output)
    path = Path(output)
    if text.endswith(("/", os.sep)) or path.is_dir():
        return path / sweep_name
    for suffix in SUFFIXES:
        if text.endswith(suffix):
            return Path(text[: -len(suffix)])
    return path


def write_atomic(path: Path, text: str) -> None:
    """Write a whole file via a temporary file, fsync and rename."""
    tmp = path.with_name(path.name + ".tmp")
    try:
        with open(tmp, "w", encoding="utf-8", newline="") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except OSError as err:  # a full disk: no temporary left behind, and the message names the file
        try:
            tmp.unlink()
        except OSError:
            pass
        raise OSError(err.errno, err.strerror or str(err), str(path)) from err


def _append_line(fd: int, line: str, fsync: bool) -> None:
    data = line.encode("utf-8")
    view = memoryview(data)
    while view:  # one write for a regular file; loop only if the kernel wrote less
        n = os.write(fd, view)
        view = view[n:]
    if fsync:
        os.fsync(fd)


def read_jsonl(path) -> tuple[list[dict], int]:
    """Complete records of a JSON-lines file and the byte length of its valid prefix.

    A torn last line (no trailing newline or invalid JSON) is ignored; an invalid line elsewhere is a
    :class:`ModelError` naming the line.
    """
    path = Path(path)
    if not path.exists():
        return [], 0
    raw = path.read_bytes()
    records, offset = [], 0
    lines = raw.split(b"\n")
    for i, line in enumerate(lines):
        last = i == len(lines) - 1
        if last:  # text after the final newline: torn (or empty)
            break
        try:
            rec = json.loads(line)
            if not isinstance(rec, dict) or "point" not in rec:
                raise ValueError("not a point record")
        except ValueError as err:
            if i == len(lines) - 2 and not lines[-1]:
                break  # a garbled final line: treat as torn
            raise ModelError(f"corrupt results record: {err}", path, f"line {i + 1}") from err
        records.append(rec)
        offset += len(line) + 1
    return records, offset


def _fmt(value) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else str(value)
    if isinstance(value, (list, tuple, dict)):
        return json.dumps(value)
    return str(value)


def record_value(record: dict, name: str, angular=()):
    """A value of one record by column name: a parameter, a record field, a root load
    (:mod:`trimopt.study.loads`), a trim input or output [SI], or ``name_deg`` (degrees) for a name in
    ``angular``; None when absent."""
    params = record.get("parameters", {})
    if name in params:
        return params[name]
    if name in record and name not in ("result", "parameters", "loads"):
        return record[name]
    loads = record.get("loads") or {}
    if name in loads:
        return loads[name]
    result = record.get("result") or {}
    inputs, outputs = result.get("inputs", {}), result.get("outputs", {})
    if name.endswith("_deg") and name[:-4] in angular:
        v = inputs.get(name[:-4], outputs.get(name[:-4]))
        return None if v is None else math.degrees(v)
    if name in inputs:
        return inputs[name]
    return outputs.get(name)


def csv_row(record: dict, columns: list[str], angular=()) -> list[str]:
    """The CSV cells of one record for ``columns`` (see :func:`record_value`)."""
    return [_fmt(record_value(record, col, angular)) for col in columns]


def _csv_line(cells: list[str]) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(cells)
    return buf.getvalue()


class ResultStore:
    """Append-only results of one sweep (see the module docstring).

    Parameters
    ----------
    stem : path-like
        Results stem: files ``STEM.jsonl``, ``STEM.csv``, ``STEM.sweep.json``.
    meta : dict
        The plan: ``points`` (index and parameter values), ``chunks``, ``columns`` (CSV), ``angular``
        (names whose ``_deg`` columns derive from radians) and provenance.
    resume : bool
        Reuse existing files (they must come from the same sweep) and skip the points already done.
    overwrite : bool
        Start afresh even if results exist.
    fsync : bool
        fsync the appended lines in groups (:data:`SYNC_INTERVAL`) and at the close (durability against
        power loss; off only for benchmarks).

    Attributes
    ----------
    done : dict of int to dict
        Records already in the store, by point index.
    meta : dict
        The plan in force (the stored one on resume).
    """

    def __init__(self, stem, meta: dict, resume: bool = False, overwrite: bool = False, fsync: bool = True):
        self.paths = result_paths(stem)
        self.fsync = fsync
        self._synced_at = time.monotonic()  # the files are written atomically (fsync-ed) when opened, or as an
        # earlier run left them (resume)
        self._fd_jsonl: int | None = None
        self._fd_csv: int | None = None
        self._fd_lock: int | None = None
        folder = self.paths["jsonl"].parent
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            blocker = next((p for p in (folder, *folder.parents) if p.exists() and not p.is_dir()), None)
            why = f"{blocker} is a file, not a folder" if blocker is not None else (err.strerror or str(err))
            raise ModelError(f"cannot create the results folder {folder}: {why}", folder, "--output") from err
        self._lock()
        try:
            self._open(meta, resume, overwrite)
        except BaseException:
            self.close()
            raise

    def _lock(self) -> None:
        """Take ``STEM.lock`` (non-blocking flock) or raise ModelError naming the holder's pid."""
        if fcntl is None:
            return
        path = self.paths["lock"]
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = os.read(fd, 64).decode("ascii", "replace").strip() or "?"
            os.close(fd)
            raise ModelError(f"another sweep (pid {holder}) is writing these results; wait for it to end or use "
                             f"another --output", path) from None
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode("ascii"))
        self._fd_lock = fd

    def _open(self, meta: dict, resume: bool, overwrite: bool) -> None:
        exists = any(self.paths[k].exists() for k in ("jsonl", "csv", "meta"))
        if exists and not (resume or overwrite):
            raise ModelError("results already exist; pass --resume to continue them or --overwrite to start afresh",
                             self.paths["jsonl"])
        self.done: dict[int, dict] = {}
        if resume and not self.paths["meta"].exists() and self.paths["jsonl"].exists() \
                and self.paths["jsonl"].stat().st_size:
            raise ModelError("results without their plan STEM.sweep.json; cannot resume", self.paths["jsonl"])
        if resume and self.paths["meta"].exists():
            self.meta = self._check_meta(meta)
            records, valid = read_jsonl(self.paths["jsonl"])
            for rec in records:
                self.done.setdefault(int(rec["point"]), rec)
            if (not self.paths["jsonl"].exists() or len(self.done) != len(records)
                    or valid != self.paths["jsonl"].stat().st_size):
                write_atomic(self.paths["jsonl"], "".join(
                    json.dumps(r, allow_nan=True) + "\n" for r in sorted(self.done.values(), key=_order(self.meta))))
        else:
            self.meta = dict(meta, format=FORMAT)
            write_atomic(self.paths["meta"], json.dumps(self.meta, indent=1, allow_nan=True))
            write_atomic(self.paths["jsonl"], "")
        self.columns = list(self.meta["columns"])
        self.angular = set(self.meta.get("angular", ()))
        # the CSV row of every stored point, as written (the close rewrites the table in point order from them)
        self._csv_rows = {k: _csv_line(csv_row(r, self.columns, self.angular)) for k, r in self.done.items()}
        ordered = sorted(self.done, key=lambda k: _order(self.meta)(self.done[k]))
        write_atomic(self.paths["csv"], _csv_line(self.columns) + "".join(self._csv_rows[k] for k in ordered))
        flags = os.O_WRONLY | os.O_APPEND | getattr(os, "O_BINARY", 0)
        self._fd_jsonl = os.open(self.paths["jsonl"], flags)
        self._fd_csv = os.open(self.paths["csv"], flags)

    def _check_meta(self, meta: dict) -> dict:
        path = self.paths["meta"]
        try:
            stored = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as err:
            raise ModelError(f"cannot read the sweep plan: {err}", path) from err
        if stored.get("format") != FORMAT:
            raise ModelError(f"unknown results format {stored.get('format')!r}", path, "format")
        for key in ("parameters", "points", "case", "overrides", "loads"):
            if key in ("overrides", "loads") and key not in stored:  # a plan of an older trimopt: not recorded
                continue
            if json.loads(json.dumps(meta.get(key))) != stored.get(key):
                raise ModelError("these results come from a different sweep; use another --output or "
                                 "--overwrite", path, key)
        if "trimopt_version" in meta and stored.get("trimopt_version") != meta["trimopt_version"]:
            raise ModelError(f"these results were written by trimopt {stored.get('trimopt_version')!r}, this is "
                             f"{meta['trimopt_version']!r}: resuming would mix results of two versions; use "
                             f"--overwrite or another --output", path, "trimopt_version")
        if "input_files" in meta:
            if "input_files" not in stored:
                warnings.warn(TrimoptWarning("the stored plan has no input-file hashes (older trimopt): cannot "
                                             "check that the case and model files are unchanged", path),
                              stacklevel=3)
            else:
                now = meta["input_files"]
                for name, digest in stored["input_files"].items():
                    if name not in now and not Path(name).exists():
                        raise ModelError(f"input file {name} of these results no longer exists: resuming would "
                                         f"mix models; use --overwrite or another --output", path, "input_files")
                    current = now.get(name) or file_hashes([name])[name]
                    if current != digest:
                        raise ModelError(f"input file {name} changed since these results were started: resuming "
                                         f"would mix two models; restore it, or use --overwrite or another "
                                         f"--output", path, "input_files")
        return stored

    def append(self, record: dict) -> None:
        """Record one finished point: a JSON line, then a CSV row, each one write; both files fsync-ed when the
        point took :data:`SYNC_INTERVAL` or longer (its ``wall_time``) or that long has passed since they last
        were."""
        point = int(record["point"])
        if point in self.done:
            return
        if self._fd_jsonl is None or self._fd_csv is None:
            raise ModelError("the results are closed: nothing more can be appended", self.paths["jsonl"])
        now = time.monotonic()
        slow = float(record.get("wall_time") or 0.0) >= SYNC_INTERVAL
        sync = self.fsync and (slow or now - self._synced_at >= SYNC_INTERVAL)
        row = _csv_line(csv_row(record, self.columns, self.angular))
        for fd, name, line in ((self._fd_jsonl, "jsonl", json.dumps(record, allow_nan=True) + "\n"),
                               (self._fd_csv, "csv", row)):
            try:
                _append_line(fd, line, sync)
            except OSError as err:  # a full disk: name the file (a torn line is cut off on --resume)
                raise OSError(err.errno, err.strerror or str(err), str(self.paths[name])) from err
        if sync:
            self._synced_at = now
        self.done[point] = record
        self._csv_rows[point] = row

    def sync(self) -> None:
        """fsync the appended results now (what :meth:`close` does before it closes them).

        Raises
        ------
        OSError
            Naming the results file that could not be synced.
        """
        for fd, name in ((self._fd_jsonl, "jsonl"), (self._fd_csv, "csv")):
            if fd is not None:
                try:
                    os.fsync(fd)
                except OSError as err:
                    raise OSError(err.errno, err.strerror or str(err), str(self.paths[name])) from err
        self._synced_at = time.monotonic()

    def close(self) -> None:
        """Sync the appended results, rewrite the CSV in point order, close the files and release (and
        remove) the lock.

        Raises
        ------
        OSError
            When the appended results could not be synced (naming the file), after the files are closed
            and the lock released: what was written may not be on disk.
        """
        unsynced = None
        if self.fsync:
            try:
                self.sync()
            except OSError as err:  # closing must still release the lock; raised at the end
                unsynced = err
        if self._fd_csv is not None:
            try:  # rows were appended in solve order; the finished table is in point order
                write_atomic(self.paths["csv"], _csv_line(self.columns) + "".join(
                    self._csv_rows[k] for k in sorted(self.done)))
            except OSError:
                pass  # the appended CSV stays valid (rows in solve order); the JSON lines are authoritative
        for fd in (self._fd_jsonl, self._fd_csv):
            if fd is not None:
                try:
                    os.close(fd)
                except OSError:
                    pass
        self._fd_jsonl = self._fd_csv = None
        if self._fd_lock is not None:
            try:
                self.paths["lock"].unlink()
            except OSError:
                pass
            os.close(self._fd_lock)  # closing releases the flock
            self._fd_lock = None
        if unsynced is not None:
            raise unsynced

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _order(meta: dict):
    rank = {p: i for i, p in enumerate(p for chunk in meta.get("chunks", []) for p in chunk)}
    return lambda rec: (rank.get(int(rec["point"]), len(rank)), int(rec["point"]))


def load_records(path) -> list[dict]:
    """The records of a results file or stem (``.jsonl``), sorted by point index."""
    paths = result_paths(results_stem(path, ""))
    records, _ = read_jsonl(paths["jsonl"])
    if not records and not paths["jsonl"].exists():
        raise ModelError("results file not found", paths["jsonl"])
    unique: dict[int, dict] = {}
    for rec in records:
        unique.setdefault(int(rec["point"]), rec)
    return [unique[k] for k in sorted(unique)]


__all__ = ["SYNC_INTERVAL", "ResultStore", "csv_row", "file_hashes", "record_value", "load_records", "read_jsonl", "result_paths", "results_stem", "write_atomic"]
