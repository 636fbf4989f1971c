"""Run every ``benchmarks/bench_*.py`` (each has a ``main()`` printing its own side-by-side table).

Usage: ``python benchmarks/run_all.py [NAME ...]`` (``make bench`` runs them all).
Benchmarks print ratios measured in the same run; nothing here asserts on time.
"""

from __future__ import annotations

import importlib.util
import sys
import time
import traceback
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main(argv=None) -> int:
    names = (argv if argv is not None else sys.argv[1:]) or None
    failed: list[str] = []
    for path in sorted(HERE.glob("bench_*.py")):
        if names and path.stem not in names and path.stem.removeprefix("bench_") not in names:
            continue
        print(f"\n=== {path.stem} ===", flush=True)
        spec = importlib.util.spec_from_file_location(path.stem, path)
        module = importlib.util.module_from_spec(spec)
        t0 = time.perf_counter()
        try:
            spec.loader.exec_module(module)
            module.main()
        except Exception:  # noqa: BLE001 - a broken benchmark must not hide the others
            failed.append(path.stem)
            traceback.print_exc()
        print(f"--- {path.stem}: {time.perf_counter() - t0:.1f} s", flush=True)
    from goals import table

    summary = table()
    if summary or failed:
        print("\n=== goals of issue 15, as this run measured them ===\n" + summary, flush=True)
    if failed:
        print(f"not measured (the benchmark failed, see above): the goals of {', '.join(failed)}", flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
