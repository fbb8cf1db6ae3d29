"""Paired speed check of a change: the engine of two checkouts stepped in alternating rounds.

    python tests/speed_pair.py --before /path/to/old/checkout/python [--after python] [--rounds 7]

Each round runs ``python -m mpsflow.bench _case DIM SPACING 1 STEPS`` (the dam break, one thread)
once with each checkout's ``python/`` folder first on ``PYTHONPATH``, in alternating order, and
prints the per-round ratio after/before of the steps per second and their median: on a shared,
noisy machine only ratios measured side by side mean anything. Build each checkout's extension
first (``maturin develop --release``, or copy its ``_core*.so`` into its ``python/mpsflow/``).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys

CASES = [(2, 0.005, 100), (2, 0.0025, 40), (3, 0.01, 40)]


def steps_per_second(python_dir: str, dim: int, spacing: float, steps: int) -> float:
    env = {**os.environ, "PYTHONPATH": os.path.abspath(python_dir)}
    cmd = [sys.executable, "-m", "mpsflow.bench", "_case", str(dim), str(spacing), "1", str(steps)]
    out = subprocess.run(cmd, env=env, check=True, capture_output=True, text=True).stdout
    return float(json.loads(out.strip().splitlines()[-1])["steps_per_s"])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--before", required=True, help="the python/ folder of the checkout before the change")
    ap.add_argument("--after", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "python"))
    ap.add_argument("--rounds", type=int, default=7)
    args = ap.parse_args(argv)
    print("| case | particles steps | after/before per round | median |")
    print("|---|---|---|---|")
    for dim, spacing, steps in CASES:
        ratios = []
        for r in range(args.rounds):
            order = [("before", args.before), ("after", args.after)]
            if r % 2:
                order.reverse()
            rate = {name: steps_per_second(path, dim, spacing, steps) for name, path in order}
            ratios.append(rate["after"] / rate["before"])
        cells = " ".join(f"{x:.3f}" for x in ratios)
        print(f"| {dim}-D dam break, l0 = {spacing} | {steps} | {cells} | {statistics.median(ratios):.3f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
