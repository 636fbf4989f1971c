"""Default threads under load (issue 15, goal 3): a VLM solve with the thread settings a user gets (nothing set)
against the same solve on one thread, while another process keeps one CPU busy. Goal: within 10 %.

What "default" is: the library's VLM pool takes the CPUs the 1-minute load average leaves idle
(:func:`trimopt.threads.idle_cpus`, read once per process) and BLAS runs single-threaded inside it and in the
VLM's own linear algebra (the LU, solves and refinement: :func:`trimopt.threads.blas_beside_the_pool`); other BLAS
keeps its own default; the ``trimopt`` command also limits BLAS to the idle CPUs. Measured:

* ``solve``: one-off ``solve_vlm`` of a 1600-panel wing (influence + LU + loads), best of 3 in a fresh process;
* ``trim``: the command ``trimopt trim`` of the elastic transport (partitioned FSI), a whole process.

Each is run with no thread variable set (``OMP_NUM_THREADS``, ``OPENBLAS_NUM_THREADS``, ``MKL_NUM_THREADS``,
``TRIMOPT_NUM_THREADS`` removed) and with all of them 1, alternately, ``--rounds`` times; the ratio is the
median of the per-round ratios. The idle rounds wait (at most ``--settle`` seconds) for the 1-minute load
average to fall below 0.5; then the busy process starts, and the loaded rounds wait until the load average has
reached 1 (one CPU's worth, at most ``--settle`` seconds): the default follows the load average, as on a
shared machine where the other work has been running for a while.

    python benchmarks/bench_threads.py [--rounds 5] [--settle 75]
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
THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "TRIMOPT_NUM_THREADS")
#: One-off solve of a 1600-panel wing (40 x 20 per side), best of 3 after a warm-up; prints its seconds.
SOLVE = """
import time
from trimopt.aero.geometry import LiftingSurface, Reference, Section
from trimopt.aero.lattice import build_lattice
from trimopt.aero.vlm import solve_vlm
w = LiftingSurface("wing", [Section([0, 0, 0], 1.0), Section([0, 4.0, 0], 1.0)], n_chord=20, n_span=40,
                   span_spacing="uniform", chord_spacing="cosine")
lat, ref = build_lattice([w]), Reference(S=8.0, cbar=1.0, b=8.0, point_g=(0.25, 0.0, 0.0))
solve_vlm(lat, ref, 50.0, 0.05, mach=0.3)
best = float("inf")
for _ in range(3):
    t0 = time.perf_counter(); solve_vlm(lat, ref, 50.0, 0.05, mach=0.3); best = min(best, time.perf_counter() - t0)
print(best)
"""


def environments() -> tuple[dict, dict]:
    """``(default, one thread)``: the caller's environment without the thread variables, and with them at 1."""
    base = {k: v for k, v in os.environ.items() if k not in THREAD_VARIABLES}
    base.pop("PYTHONDONTWRITEBYTECODE", None)
    base["TRIMOPT_CACHE_DIR"] = "off"
    return base, dict(base, **{k: "1" for k in THREAD_VARIABLES})


def solve_seconds(env) -> float:
    """The best one-off solve time [s] a fresh process reports."""
    run = subprocess.run([sys.executable, "-c", SOLVE], env=env, capture_output=True, text=True, cwd=ROOT)
    if run.returncode:
        raise RuntimeError(f"the solve child exited {run.returncode}: {run.stderr[-1500:]}")
    return float(run.stdout.split()[-1])


def trim_seconds(env, out) -> float:
    """Wall time [s] of ``trimopt trim`` of the elastic transport (a whole process)."""
    script = Path(sys.executable).parent / "trimopt"
    cmd = ([str(script)] if script.exists() else [sys.executable, "-m", "trimopt.cli"]) + [
        "trim", str(ROOT / "models/cases/transport_cruise_elastic.toml"), "--quiet", "--output", out]
    t0 = time.perf_counter()
    run = subprocess.run(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    if run.returncode:
        raise RuntimeError(f"{' '.join(cmd)} exited {run.returncode}: {run.stderr[-1500:]}")
    return time.perf_counter() - t0


def ratios(rounds: int, out: str) -> dict:
    """Per kind, ``(median default/one-thread ratio, median default [s], median one thread [s])``."""
    default, single = environments()
    rows: dict = {"solve": [], "trim": []}
    for _ in range(rounds):
        rows["solve"].append((solve_seconds(default), solve_seconds(single)))
        rows["trim"].append((trim_seconds(default, out), trim_seconds(single, out)))
    return {k: (statistics.median(a / b for a, b in v), statistics.median(a for a, _ in v),
                statistics.median(b for _, b in v)) for k, v in rows.items()}


def settle(done, seconds: float) -> None:
    """Wait until ``done(1-minute load average)`` or ``seconds`` have passed."""
    t0 = time.perf_counter()
    while not done(os.getloadavg()[0]) and time.perf_counter() - t0 < seconds:
        time.sleep(1.0)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--settle", type=float, default=90.0)
    args = parser.parse_args([] if argv is None and __name__ != "__main__" else argv)
    with tempfile.TemporaryDirectory() as tmp:
        out = str(Path(tmp) / "trim.json")
        settle(lambda load: load < 0.5, args.settle)
        idle_load = os.getloadavg()[0]
        idle = ratios(args.rounds, out)
        busy = subprocess.Popen([sys.executable, "-c", "while True: pass"])
        try:
            settle(lambda load: load >= 1.0, args.settle)
            load = os.getloadavg()[0]
            loaded = ratios(args.rounds, out)
        finally:
            busy.kill()
            busy.wait()
    print(f"default threads / one thread, {os.cpu_count()} CPUs; medians of {args.rounds} alternating rounds")
    print(f"{'':>34} {'idle (load ' + format(idle_load, '.2f') + ')':>24} {'one CPU busy (load ' + format(load, '.2f') + ')':>28}")
    labels = {"solve": "one-off VLM solve, 1600 panels", "trim": "trimopt trim, elastic transport"}
    for kind, label in labels.items():
        (ri, di, si), (rl, dl, sl) = idle[kind], loaded[kind]
        print(f"{label:>34} {ri:6.2f} ({di:.3f} / {si:.3f} s) {rl:12.2f} ({dl:.3f} / {sl:.3f} s)")
        record(f"default threads / one thread under load (one CPU busy), {label}", rl, 1.10)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
