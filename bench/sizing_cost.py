"""Cost of the live actuator sizing as its history fills (a script, not a test).

Feeds ``SizingStep`` (what the sizing node's worker process runs) synthetic 1 kHz frames of
a walk: strides of 1.1 s, each foot loaded for 60 % of its stride, gait-like torques, with
``config/actuators.yaml``. It times every ``step`` call and reports the time of the sizings
(the calls that end a right stride) against the frames kept, and the mean cost a frame.
A sizing must take well under a stride (1.1 s) for the worker to keep up.

    .venv/bin/python bench/sizing_cost.py                  # 180 s of frames, history 120 s
    .venv/bin/python bench/sizing_cost.py --seconds 300 --out sizing.json
    .venv/bin/python bench/sizing_cost.py --bag BAG --config config/demo.yaml   # offline

With ``--bag``, it processes the bag and times ``exo process``'s sizing output
(``write_result_sizing``: the streaming stage over every frame, then the hindsight pass).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from exo_core.names import COORDINATES, JOINTS  # noqa: E402
from exo_pipeline.live_steps import SizingStep  # noqa: E402
from exo_pipeline.sizing_outputs import DEFAULT_ACTUATORS  # noqa: E402
from exo_sizing.catalogue import load_actuators  # noqa: E402

RATE = 1000.0
STRIDE = 1.1  # s
AMPLITUDE = {"hip": 60.0, "knee": 45.0, "ankle": 110.0}  # N m, about a 75 kg walker


def frame(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, float]]:
    """Torque, speed, acceleration (COORDINATES order) and foot forces at time ``t``."""
    w = 2 * np.pi / STRIDE
    tau, qd, qdd = (np.zeros(len(COORDINATES)) for _ in range(3))
    for j in JOINTS:
        k, shift = COORDINATES.index(j), 0.5 * STRIDE * j.endswith("_l")
        ph = w * (t + shift)
        tau[k] = AMPLITUDE[j[:-2]] * np.sin(ph)
        qd[k] = 4.0 * np.cos(ph)
        qdd[k] = -4.0 * w * np.sin(ph)
    fz = {leg: 700.0 if ((t + s) % STRIDE) < 0.6 * STRIDE else 0.0
          for leg, s in (("right", 0.0), ("left", 0.5 * STRIDE))}  # fmt: skip
    return tau, qd, qdd, fz


def main() -> None:
    """Feed the frames, time every step, print (and optionally write) the figures."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=180.0, help="s of frames fed")
    ap.add_argument("--history", type=float, default=120.0, help="SizingStep history, s")
    ap.add_argument("--out", type=Path, help="write the figures as JSON")
    ap.add_argument("--bag", type=Path, help="time exo process's sizing of this bag instead")
    ap.add_argument("--config", type=Path, default=ROOT / "config" / "demo.yaml",
                    help="pipeline config for --bag")
    args = ap.parse_args()
    if args.bag:
        offline(args.bag, args.config)
        return
    step = SizingStep(load_actuators(DEFAULT_ACTUATORS), args.history)
    n = int(args.seconds * RATE)
    frames = [frame(k / RATE) for k in range(n)]
    cost = np.empty(n)
    sizings: list[tuple[float, int, float]] = []  # (t, frames kept, s)
    for k, (tau, qd, qdd, fz) in enumerate(frames):
        t0 = time.perf_counter()
        done = step.step(k / RATE, tau, qd, qdd, fz)
        cost[k] = time.perf_counter() - t0
        if done is not None:
            kept = step.frames if hasattr(step, "frames") else len(step.t)
            sizings.append((k / RATE, kept, cost[k]))
    s = np.array([c for _, _, c in sizings])
    print(f"{n} frames, {len(sizings)} sizings, history {args.history:g} s")
    print(f"mean cost a frame (sizings included): {1e6 * cost.mean():.1f} us")
    print(f"sizing time: median {1e3 * np.median(s):.1f} ms, max {1e3 * s.max():.1f} ms")
    for kept_s in (10, 30, 60, 120, 180):
        near = [c for _, kept, c in sizings if abs(kept / RATE - kept_s) < 1.5]
        if near:
            print(f"  at ~{kept_s} s kept: {1e3 * float(np.median(near)):.1f} ms a sizing")
    if args.out:
        figures = {
            "frames": n,
            "sizings": [{"t": t, "kept": kept, "s": c} for t, kept, c in sizings],
            "mean_frame_us": 1e6 * float(cost.mean()),
        }
        args.out.write_text(json.dumps(figures, indent=1))


def offline(bag: Path, config: Path) -> None:
    """Process ``bag``, then time its sizing output (CPU s), messages dropped."""
    from types import SimpleNamespace

    from exo_io.config import load_config
    from exo_pipeline.offline import load_trial, process_trial
    from exo_pipeline.sizing_outputs import write_result_sizing

    cfg = load_config(config)
    res = process_trial(load_trial(bag, cfg), cfg)
    count = [0]
    w = SimpleNamespace(new=lambda _m: SimpleNamespace(),
                        write=lambda *_a: count.__setitem__(0, count[0] + 1))
    t0 = time.process_time()
    write_result_sizing(w, res)
    took = time.process_time() - t0
    print(f"{bag}: {len(res.estimates)} frames, {count[0]} sizing messages, {took:.2f} s CPU")


if __name__ == "__main__":
    main()
