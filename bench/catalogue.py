"""Timing of the fault catalogue's ground-side rows: how long the bridge takes to end each case.

    python bench/catalogue.py [--repeat 3] [--only ID[,ID...]]

Each row of tests/reliability/test_catalogue.py's GROUND table (the bridge
against a scripted misbehaving vehicle on loopback, with the catalogue's short
timeouts: transfer 0.3 s, item 0.1 s, 3 retries) runs --repeat times. The
table gives the row's budget (derived from those timeouts), the median and the
largest wall time of the bridge's call, and whether the largest stayed within
the budget. The tests check the outcome of every row and allow a multiple of
the budget; this is where the budget itself is measured.
"""

from __future__ import annotations

import argparse
import logging
import os
import platform
import statistics
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests" / "reliability"))

from test_catalogue import GROUND, run_ground_case  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=3, help="runs of each row (default 3)")
    p.add_argument("--only", default="", help="comma-separated row ids (default: every row)")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.ERROR)  # the rows' failures are expected: no warnings between the rows
    if args.repeat < 1:
        p.error(f"--repeat must be >= 1, got {args.repeat}")
    wanted = {s for s in args.only.split(",") if s}
    cases = [c for c in GROUND if not wanted or c.id in wanted]
    if wanted - {c.id for c in cases}:
        p.error(f"--only: unknown row ids {sorted(wanted - {c.id for c in cases})}; see tests/reliability/test_catalogue.py")
    print(
        f"{platform.system()} {platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}; "
        f"{args.repeat} runs a row"
    )
    print()
    print("| row | budget s | median s | max s | within budget |")
    print("|---|---:|---:|---:|---|")
    over = 0
    for case in cases:
        times = [run_ground_case(case).elapsed_s for _ in range(args.repeat)]
        worst = max(times)
        ok = worst <= case.budget_s
        over += not ok
        print(f"| {case.id} | {case.budget_s:.2f} | {statistics.median(times):.3f} | {worst:.3f} | {'yes' if ok else 'NO'} |")
    print()
    print(f"{len(cases) - over} of {len(cases)} rows within budget")
    return 0


if __name__ == "__main__":
    sys.exit(main())
