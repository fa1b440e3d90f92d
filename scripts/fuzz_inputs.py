"""A fuzz campaign over hostile inputs, larger than the suite's (tests/test_fuzz.py).

Runs the suite's seeded mutator for N cases in this process and prints every case that breaks
the contract (exit 0 with a plausible answer, or exit 2 with one line), the slowest cases and
the peak resident memory. Each case runs under an alarm of --timeout seconds.

    python scripts/fuzz_inputs.py --cases 1500 --seed 14
"""

from __future__ import annotations

import argparse
import importlib.util
import resource
import signal
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _fuzz_module():
    spec = importlib.util.spec_from_file_location("test_fuzz", ROOT / "tests" / "test_fuzz.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["test_fuzz"] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


class _Timeout(BaseException):
    pass


def _alarm(*_):
    raise _Timeout


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=1500)
    parser.add_argument("--seed", type=int, default=14)
    parser.add_argument("--timeout", type=float, default=30.0, help="per case [s]")
    parser.add_argument(
        "--command", action="append", help="only the seeds of this command (move, modal, ...)"
    )
    parser.add_argument("--progress", action="store_true", help="print findings as found")
    args = parser.parse_args()
    fuzz = _fuzz_module()
    signal.signal(signal.SIGALRM, _alarm)
    findings, times, outcomes = [], [], Counter()
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        cases = fuzz.make_cases(args.cases, args.seed, full=True)
        if args.command:
            cases = [c for c in cases if c.argv[0] in args.command]
        for i, case in enumerate(cases):
            start = time.perf_counter()
            signal.setitimer(signal.ITIMER_REAL, args.timeout)
            try:
                status, out, err = fuzz.run_case(case, Path(tmp) / f"c{i}")
            except _Timeout:
                status, out, err = f"timeout after {args.timeout:g} s", "", ""
            finally:
                signal.setitimer(signal.ITIMER_REAL, 0)
            times.append((time.perf_counter() - start, case.label))
            outcomes[(case.label.split(":")[1], status if isinstance(status, int) else "X")] += 1
            problem = fuzz.violation(case, status, out, err)
            if problem:
                findings.append(f"{case.label}: {problem}")
                if args.progress:
                    print("finding:", findings[-1][:400], flush=True)
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"{len(times)} cases in {time.perf_counter() - t0:.1f} s, peak RSS {peak_mb:.0f} MB")
    print("outcomes (seed, exit):", dict(sorted(outcomes.items(), key=str)))
    print("slowest:")
    for dt, label in sorted(times, reverse=True)[:5]:
        print(f"  {dt:7.2f} s  {label[:110]}")
    print(f"{len(findings)} findings")
    for line in findings:
        print("  " + line[:400])
    return 1 if findings else 0


if __name__ == "__main__":
    sys.exit(main())
