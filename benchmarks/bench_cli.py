"""Command-line start-up: ``trimopt trim CASE --quiet`` of the rigid transport against importing what any trim
needs, ``python -c "import numpy, scipy.linalg, casadi"`` (issue 15, goal 2: within 1.5x).

Both are whole processes of this interpreter, run alternately ``--rounds`` times after one warm-up of each
(the file cache, and trimopt's cache of the model's precomputed forms in a temporary folder: the trim of a
model run before, as a user runs it), and then with nothing cached (the first run of a model); the thread
settings are the caller's, the same for both (``make bench``: one thread; the command keeps
``TRIMOPT_NUM_THREADS`` when it is set). Bytecode is written (``PYTHONDONTWRITEBYTECODE`` is dropped for the
children): without it every changed module compiles at each start, 7 ms for ``aero/lattice.py`` alone. The ratio is
the median of the per-round ratios (this shared machine's speed drifts).

    python benchmarks/bench_cli.py [--rounds 9]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from goals import record

ROOT = Path(__file__).resolve().parents[1]
CASE = ROOT / "models" / "cases" / "transport_cruise.toml"
ANCHOR = [sys.executable, "-c", "import numpy, scipy.linalg, casadi"]


def wall(cmd, cwd, env) -> float:
    """Wall time [s] of one run of ``cmd``; RuntimeError with its error output when it fails."""
    t0 = time.perf_counter()
    run = subprocess.run(cmd, cwd=cwd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    elapsed = time.perf_counter() - t0
    if run.returncode:
        raise RuntimeError(f"{' '.join(cmd)} exited {run.returncode}: {run.stderr[-1500:]}")
    return elapsed


def trimopt_command() -> list[str]:
    """The ``trimopt`` console script of this interpreter's environment (what users run), else the module."""
    script = Path(sys.executable).parent / "trimopt"
    return [str(script)] if script.exists() else [sys.executable, "-m", "trimopt.cli"]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--rounds", type=int, default=9)
    args = parser.parse_args([] if argv is None and __name__ != "__main__" else argv)
    with tempfile.TemporaryDirectory() as tmp:
        trim = trimopt_command() + ["trim", str(CASE), "--quiet"]
        for label, cache in (("a model run before (its precomputed forms cached)", tmp),
                             ("the first run of a model (nothing cached)", "off")):
            env = dict(os.environ, TRIMOPT_CACHE_DIR=cache)
            env.pop("PYTHONDONTWRITEBYTECODE", None)  # an installed package has its bytecode (the warm-up writes it)
            wall(ANCHOR, tmp, env), wall(trim, tmp, env)  # warm-up: the file cache (and trimopt's cache)
            rows = [(wall(ANCHOR, tmp, env), wall(trim, tmp, env)) for _ in range(args.rounds)]
            a, t = statistics.median(r[0] for r in rows), statistics.median(r[1] for r in rows)
            ratio = statistics.median(r[1] / r[0] for r in rows)
            print(f"trimopt trim {CASE.name} --quiet, {label}: {t:.3f} s; import numpy, scipy.linalg, casadi: "
                  f"{a:.3f} s; ratio {ratio:.2f} (goal <= 1.5; medians of {args.rounds} alternating runs)")
            record(f"CLI rigid trim / import of numpy, scipy.linalg, casadi; {label.split(' (')[0]}", ratio, 1.5)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
