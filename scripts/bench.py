"""Benchmarks of phr-sim: speed is measured here, correctness in the tests.

Run ``python scripts/bench.py [section ...]``; each section prints its figures and, where a target
exists, the target and a ratio against a baseline measured in the same run.
"""

from __future__ import annotations

import statistics
import sys
import time
from typing import Callable

import numpy as np


def timed(fn: Callable[[], object], repeat: int = 7, number: int = 1) -> float:
    """Median seconds per call of ``fn`` over ``repeat`` rounds of ``number`` calls."""
    samples = []
    for _ in range(repeat):
        start = time.perf_counter()
        for _ in range(number):
            fn()
        samples.append((time.perf_counter() - start) / number)
    return statistics.median(samples)


def bench_kinematics() -> None:
    from phr_sim import kinematics

    kinematics.parallel_pendulum("thigh", 0.22)
    scalar = timed(lambda: kinematics.parallel_pendulum("thigh", 0.22, 0.5, 10.0), repeat=7, number=2000)
    lengths = np.linspace(0.198, 0.248, 1_000_000)
    vector = timed(lambda: kinematics.parallel_pendulum("thigh", lengths, 0.5, 10.0), repeat=5)
    rate = lengths.size / vector
    print("kinematics.parallel_pendulum")
    print(f"  scalar call       {scalar * 1e6:8.2f} us   (target <= 20 us)")
    print(f"  vectorised        {rate / 1e6:8.2f} M lengths/s   (target >= 1 M/s; {scalar * rate:.0f}x the scalar rate)")


SECTIONS = {"kinematics": bench_kinematics}


def main(argv: list[str]) -> int:
    names = argv or list(SECTIONS)
    unknown = [n for n in names if n not in SECTIONS]
    if unknown:
        print(f"unknown section(s) {unknown}; choose from {list(SECTIONS)}", file=sys.stderr)
        return 2
    for name in names:
        SECTIONS[name]()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
