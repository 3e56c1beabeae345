#!/usr/bin/env python
"""Long fuzzing profile of the recording readers and the config parser.

Runs the same targets as ``tests/test_fuzz_readers.py`` and
``tests/pipeline/test_config_fuzz.py`` (damaged TIFF/BigTIFF/ImageJ stacks, ``.b16``
bytes and headers, numbered sequences, PCO timestamps, ``recording.toml``)
with many more hypothesis examples, and prints how many cases ran per target
and the first (shrunk) crash of each target, if any.

Usage::

    python scripts/fuzz_long.py                    # 5000 examples per target
    python scripts/fuzz_long.py -n 20000 -t tiff -t b16_header
    python scripts/fuzz_long.py --list

The address space is limited (``--mem-gb``, default 8) so that a reader which
believes a damaged header and allocates a huge array fails with MemoryError
(a reported crash) instead of eating the machine. Exit status 1 if any target
crashed.
"""
from __future__ import annotations

import argparse
import os
import resource
import sys
import time
import traceback
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))
sys.path.insert(0, str(HERE.parent / "tests" / "pipeline"))   # test_config_fuzz
sys.path.insert(0, str(HERE.parent))
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")


def _targets():
    import test_config_fuzz as fc
    import test_fuzz_readers as fr

    out = {}
    for mod in (fr, fc):
        for name, (strategy, fn) in mod.TARGETS.items():
            out[name] = (strategy, fn)
    return out


def run_target(name, strategy_factory, fn, n, seed):
    from hypothesis import HealthCheck, given, seed as hseed, settings

    count = {"calls": 0}
    outcomes: dict[str, int] = {}

    def counted(x):
        count["calls"] += 1
        result = fn(x) or "ok"
        outcomes[result] = outcomes.get(result, 0) + 1

    test = settings(max_examples=n, deadline=None, database=None, print_blob=True,
                    suppress_health_check=list(HealthCheck))(given(strategy_factory())(counted))
    if seed is not None:
        test = hseed(seed)(test)
    t0 = time.perf_counter()
    crash = None
    try:
        test()
    except BaseException as exc:  # noqa: BLE001 - a crash is what we are looking for
        if isinstance(exc, KeyboardInterrupt):
            raise
        notes = "\n".join(getattr(exc, "__notes__", []))
        tb = "".join(traceback.format_exception_only(type(exc), exc)).strip()
        crash = f"{tb}\n{notes}".strip()
    return count["calls"], time.perf_counter() - t0, crash, outcomes


def _share(outcomes: dict[str, int]) -> str:
    total = sum(outcomes.values()) or 1
    items = sorted(outcomes.items(), key=lambda kv: -kv[1])
    return ", ".join(f"{k} {100 * v / total:.0f}%" for k, v in items[:4])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-n", "--examples", type=int, default=5000, help="examples per target")
    ap.add_argument("-t", "--target", action="append", help="run only these targets")
    ap.add_argument("--seed", type=int, default=None, help="hypothesis seed (reproducible run)")
    ap.add_argument("--mem-gb", type=float, default=8.0, help="address-space limit, GB (0: none)")
    ap.add_argument("--list", action="store_true", help="list the targets and exit")
    args = ap.parse_args(argv)

    if args.mem_gb > 0:
        lim = int(args.mem_gb * 2**30)
        resource.setrlimit(resource.RLIMIT_AS, (lim, lim))
    import logging
    logging.getLogger("tifffile").setLevel(logging.CRITICAL)  # damaged files are expected

    targets = _targets()
    if args.list:
        print("\n".join(targets))
        return 0
    names = args.target or list(targets)
    rows = []
    for name in names:
        strategy, fn = targets[name]
        calls, secs, crash, outcomes = run_target(name, strategy, fn, args.examples, args.seed)
        rows.append((name, calls, secs, crash, outcomes))
        status = "ok" if crash is None else "CRASH"
        print(f"{name:<22} {calls:>7} cases {secs:8.1f} s  {status}  ({_share(outcomes)})",
              flush=True)
        if crash:
            print("    " + crash.replace("\n", "\n    "), flush=True)
    total = sum(r[1] for r in rows)
    n_crash = sum(1 for r in rows if r[3])
    print(f"\n{'target':<22} {'cases':>7} {'seconds':>8}  result  outcomes")
    for name, calls, secs, crash, outcomes in rows:
        print(f"{name:<22} {calls:>7} {secs:8.1f}  {'ok' if crash is None else 'CRASH':<6}  "
              f"{_share(outcomes)}")
    print(f"{'total':<22} {total:>7} {sum(r[2] for r in rows):8.1f}  {n_crash} target(s) crashed")
    return 1 if n_crash else 0


if __name__ == "__main__":
    sys.exit(main())
