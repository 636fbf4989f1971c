"""Sweep progress: a tqdm bar when tqdm is installed, else a plain status line on stderr."""

from __future__ import annotations

import sys
import time


class Progress:
    """Counts finished points.

    Parameters
    ----------
    total : int
        Points in the sweep.
    initial : int
        Points already done (resumed).
    enabled : bool
        False: silent (``--quiet``).
    stream : file
        Where to write (default ``sys.stderr``).
    desc : str
        Label.
    """

    def __init__(self, total: int, initial: int = 0, enabled: bool = True, stream=None, desc: str = "sweep"):
        self.total, self.n, self.failed = total, initial, 0
        self.enabled, self.stream, self.desc = enabled, stream or sys.stderr, desc
        self._bar, self._t0, self._last = None, time.perf_counter(), 0.0
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())
        if not enabled:
            return
        try:
            from tqdm import tqdm
        except ImportError:
            tqdm = None
        if tqdm is not None:
            self._bar = tqdm(total=total, initial=initial, desc=desc, unit="pt", file=self.stream,
                             dynamic_ncols=True, leave=True)

    def update(self, record: dict) -> None:
        """One more point finished (``record["success"]`` counts failures)."""
        self.n += 1
        self.failed += 0 if record.get("success") else 1
        if not self.enabled:
            return
        if self._bar is not None:
            self._bar.update(1)
            if self.failed:
                self._bar.set_postfix(failed=self.failed, refresh=False)
            return
        now = time.perf_counter()
        step = max(1, self.total // 20)
        if self._tty and now - self._last < 0.1 and self.n < self.total:
            return
        if not self._tty and self.n % step and self.n < self.total:
            return
        self._last = now
        line = (f"{self.desc}: {self.n}/{self.total} points, {self.failed} failed, "
                f"{now - self._t0:.1f} s")
        print(("\r" + line) if self._tty else line, end="" if self._tty else "\n", file=self.stream, flush=True)

    def write(self, line: str) -> None:
        """Print a line without breaking the bar."""
        if self._bar is not None:
            self._bar.write(line, file=self.stream)
        else:
            if self.enabled and self._tty:
                print(file=self.stream)
            print(line, file=self.stream, flush=True)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        elif self.enabled and self._tty:
            print(file=self.stream, flush=True)
            self.enabled = False


__all__ = ["Progress"]
