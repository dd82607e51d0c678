"""How late this host lets a 1 kHz loop finish its ticks, with none of exo running (a script,
not a test): the floor under the live bench's latency.

A thread wakes at each tick's deadline (absolute, ``--rate`` Hz) and burns ``--work-us`` of
its own CPU time (``time.thread_time``, so time the hypervisor steals does not count as work),
as a node would spend on a frame. A tick that finds the previous one unfinished starts when
it ends, so stalls queue the ticks behind them as they queue a suite's inputs. Lateness =
end of a tick's work - its deadline: the analogue of the live bench's stamp-to-publication
latency, for a loop with no messaging and no Python of ours. Reported per window: p50, p99,
max, the share of ticks over 2 ms, and the host's CPU steal.

    .venv/bin/python bench/host_jitter.py --seconds 120                 # wake-up only
    .venv/bin/python bench/host_jitter.py --seconds 120 --work-us 600   # a 60 %-busy loop
    .venv/bin/python bench/host_jitter.py --work-us 700 --load-us 350   # and a 35 % neighbour

``--load-us`` starts a second process at niceness 10 that burns that much CPU every tick on
its own deadlines (no lateness recorded): the live bench's load generator and the sizing
worker, which share the suite's two cores.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path[:0] = [str(Path(__file__).resolve().parent)]

from live_bench import steal_seconds  # noqa: E402


def run(rate: float, seconds: float, work_ns: int) -> np.ndarray:
    """Lateness (ns) of every tick's end after its deadline."""
    period = round(1e9 / rate)
    n = int(seconds * rate)
    late = np.empty(n, np.int64)
    now, cpu = time.monotonic_ns, time.thread_time_ns
    start = now() + 100_000_000
    for k in range(n):
        deadline = start + k * period
        wait = deadline - now()
        if wait > 0:
            time.sleep(wait * 1e-9)
        c0 = cpu()
        while cpu() - c0 < work_ns:
            pass
        late[k] = now() - deadline
    return late


def stats(late_ns: np.ndarray) -> dict[str, float]:
    """p50, p99, max (ms) and the share of ticks over 2 ms (%)."""
    ms = late_ns * 1e-6
    return {
        "p50_ms": float(np.percentile(ms, 50)),
        "p99_ms": float(np.percentile(ms, 99)),
        "max_ms": float(ms.max()),
        "over_2ms_percent": float((ms > 2.0).mean() * 100),
    }


def main() -> int:
    """Run the windows, print each, write ``--out``."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rate", type=float, default=1000.0, help="ticks per second")
    ap.add_argument("--seconds", type=float, default=120.0)
    ap.add_argument("--work-us", type=float, default=0.0, help="CPU time burnt per tick")
    ap.add_argument("--window", type=float, default=30.0, help="s per reported window")
    ap.add_argument("--load-us", type=float, default=0.0, help="a neighbour's CPU per tick")
    ap.add_argument("--out", type=Path, help="JSON with the run and its windows")
    ap.add_argument("--neighbour", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.neighbour:
        os.nice(10)
        run(args.rate, args.seconds, round(args.work_us * 1e3))
        return 0
    neighbour = None
    if args.load_us > 0:
        cmd = [sys.executable, __file__, "--neighbour", "--rate", str(args.rate)]
        cmd += ["--seconds", str(args.seconds + 5), "--work-us", str(args.load_us)]
        neighbour = subprocess.Popen(cmd)
        time.sleep(1.0)
    per = int(args.window * args.rate)
    windows, late = [], []
    for w in range(max(1, round(args.seconds / args.window))):
        s0, t0 = steal_seconds(), time.monotonic()
        got = run(args.rate, args.window, round(args.work_us * 1e3))
        steal = 100 * (steal_seconds() - s0) / (time.monotonic() - t0) / (os.cpu_count() or 1)
        windows.append({"window": w, **stats(got), "steal_percent": steal})
        late.append(got[:per])
        print(
            f"window {w}: p50 {windows[-1]['p50_ms']:.3f} p99 {windows[-1]['p99_ms']:.3f} "
            f"max {windows[-1]['max_ms']:.2f} ms, {windows[-1]['over_2ms_percent']:.2f} % "
            f"over 2 ms, steal {steal:.2f} %",
            flush=True,
        )
    if neighbour is not None:
        neighbour.kill()
        neighbour.wait()
    total = {**stats(np.concatenate(late)), "work_us": args.work_us, "rate": args.rate}
    total["load_us"] = args.load_us
    print("all:", json.dumps(total))
    if args.out:
        args.out.write_text(json.dumps({"run": total, "windows": windows}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
