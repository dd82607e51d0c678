"""Live benchmark of the exo node suite (a script, not a test): latency, throughput, drops,
CPU and memory, and a soak.

The suite runs as ``exo run`` in a child process (DDS on loopback, a random domain). This
process publishes, at each rate, one ``/joint_states/measured`` (best effort, like a driver),
then two ``/forceplate/<name>/wrench`` and four ``/imu/<segment>`` samples per tick, all
stamped with the wall clock read before the first, and subscribes ``/exo/joint_torques``
(reliable). The chain EKF is too costly for 1 kHz, so the joint-state node is told to
subscribe the four IMU topics and only count them (``monitored_imus``): they are real
subscription load, and the measured path is joint state -> Kalman -> estimate -> inverse
dynamics -> torques.

Latency = receive time here - input stamp, so it includes the last DDS hop (suite -> this
process); the torque was published a little earlier. Drops = joint-state ticks sent without a
torque received (after a drain); the suite's /diagnostics give the inputs it received.

With ``--processes 2`` the joint-state and inverse-dynamics nodes run in two ``exo run``
processes (``--nodes joint_state`` and ``--nodes inverse_dynamics``, estimates over DDS), so
the two cores share the tick; CPU and RSS are then summed over both.

``--shm`` puts bench and suite on the shared-memory host-only profile (``exo run --network
shm``); ``--bench-nice N`` lowers this load generator's priority after the suite started.

    .venv/bin/python bench/live_bench.py --rates 200 500 1000 --seconds 20 --soak 600
    .venv/bin/python bench/live_bench.py --nodes joint_state,inverse_dynamics --shm \
        --bench-nice 10 --rates 200 500 1000 --seconds 15 --soak 600 --soak-rate 1000
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import random
import signal
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from exo_msgs_py.dds import SHM_PROFILE, configure_loopback  # noqa: E402

os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(101, 200)))

import rclpy  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from exo_msgs.msg import GaitPhase  # noqa: E402
from geometry_msgs.msg import WrenchStamped  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.experimental import EventsExecutor  # noqa: E402
from sensor_msgs.msg import Imu, JointState  # noqa: E402

from exo_msgs_py import topics  # noqa: E402
from exo_msgs_py.typestore import get_typestore  # noqa: E402
from exo_ros.base import output_qos, sensor_qos  # noqa: E402
from exo_ros.gc_pauses import PROCESS as BENCH_GC  # noqa: E402
from exo_ros.gc_pauses import freeze_startup  # noqa: E402
from exo_ros.play import read_raw  # noqa: E402
from exo_sim.gait_reference import normal_gait  # noqa: E402
from exo_sim.walk_bag import SynthSettings, write_synthetic  # noqa: E402

IMUS = ("pelvis", "thigh_r", "shank_r", "thigh_l")
# the input topics in publication order within a tick (the keys of ``templates``)
INPUTS = (
    topics.JOINT_STATES_MEASURED,
    *sorted(map(topics.forceplate_wrench, ("right", "left"))),
    *map(topics.imu, IMUS),
)
STAMP = struct.Struct("<iI")
BAG = ROOT / "bags" / "walk_5kmh"
LATENCY_LOG = "latency.bin"


def walk_bag(rate: float) -> Path:
    """A synthetic 5 km/h walk (``exo synth``'s, the demo bag's subject) with joint states
    and plates sampled at ``rate`` Hz, nine whole strides long so that it loops without a
    jump; written once per rate under the temporary directory and reused.
    """
    bag = Path(tempfile.gettempdir()) / f"exo_bench_walk_{rate:g}hz"
    if not (bag / "metadata.yaml").exists():
        stride = normal_gait(5.0, 1.78).stride_time
        n = round(9 * stride * rate)
        tmp = bag.with_name(bag.name + f".{os.getpid()}")
        write_synthetic(tmp, SynthSettings(duration=n / rate, rate=rate, plate_rate=rate))
        tmp.rename(bag)
    return bag


def templates(rate: float | None = None) -> dict[str, list[bytes]]:
    """Raw CDR samples per input topic, in publication order within a tick: the joint
    states, then the plates, then one IMU sample per IMU.

    ``rate``: the walk of :func:`walk_bag` at that rate, so a stride lasts its real 1.04 s
    at any tick rate. None: the demo bag's 100 Hz frames, one per tick whatever the rate (at
    1 kHz the walk then runs 10 times too fast, as the bench did until session 6).
    """
    bag = BAG if rate is None else walk_bag(rate)
    out: dict[str, list[bytes]] = {}
    for m in read_raw(
        bag, [topics.JOINT_STATES_MEASURED, *map(topics.forceplate_wrench, ("right", "left"))]
    ):
        out.setdefault(m.topic, []).append(m.raw)
    order = [topics.JOINT_STATES_MEASURED, *(k for k in sorted(out) if "forceplate" in k)]
    every = 10 if rate is None else 1  # the demo bag's plates are at 1 kHz
    out = {k: out[k][:: every if "forceplate" in k else 1] for k in order}
    ts = get_typestore()
    t = ts.types
    imu = t["sensor_msgs/msg/Imu"](
        header=t["std_msgs/msg/Header"](
            stamp=t["builtin_interfaces/msg/Time"](sec=0, nanosec=0), frame_id="imu"
        ),
        orientation=t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
        orientation_covariance=np.full(9, 0.01),
        angular_velocity=t["geometry_msgs/msg/Vector3"](x=0.1, y=0.2, z=0.3),
        angular_velocity_covariance=np.full(9, 0.01),
        linear_acceleration=t["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=9.81),
        linear_acceleration_covariance=np.full(9, 0.01),
    )
    raw = bytes(ts.serialize_cdr(imu, "sensor_msgs/msg/Imu"))
    for seg in IMUS:
        out[topics.imu(seg)] = [raw]
    return out


def stamp_age(raw: bytes) -> float:
    """Seconds from the header stamp of a serialized message to now (wall clock)."""
    sec, nsec = STAMP.unpack_from(raw, 4)
    return (time.time_ns() - (sec * 1_000_000_000 + nsec)) * 1e-9


def stamped(raw: bytes, ns: int) -> bytes:
    """``raw`` with header.stamp set to ``ns``."""
    b = bytearray(raw)
    STAMP.pack_into(b, 4, *divmod(ns, 1_000_000_000))
    return bytes(b)


def udp_rcvbuf_errors() -> int | None:
    """The kernel's count of UDP datagrams dropped for a full socket receive buffer (all
    sockets of the machine; None where ``/proc/net/snmp`` has no such field).
    """
    try:
        lines = [ln.split() for ln in Path("/proc/net/snmp").read_text().splitlines()]
    except OSError:
        return None
    udp = [ln for ln in lines if ln and ln[0] == "Udp:"]
    if len(udp) < 2 or "RcvbufErrors" not in udp[0]:
        return None
    return int(udp[1][udp[0].index("RcvbufErrors")])


def proc_cpu_seconds(pids: list[int]) -> float:
    """Utime + stime of processes, summed (s)."""
    total = 0.0
    for pid in pids:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        total += (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    return total


def steal_seconds() -> float:
    """CPU time the hypervisor gave other guests (``/proc/stat`` steal, all CPUs), s."""
    fields = Path("/proc/stat").read_text().split("\n", 1)[0].split()
    return int(fields[8]) / os.sysconf("SC_CLK_TCK")


def child_pids(pids: list[int]) -> list[int]:
    """Child processes of ``pids`` (the suite's sizing worker), from ``/proc``."""
    out: list[int] = []
    for pid in pids:
        for task in Path(f"/proc/{pid}/task").iterdir():
            out += [int(c) for c in (task / "children").read_text().split()]
    return out


def sizing_diag(diag: dict[str, str]) -> dict[str, str]:
    """The sizing node's diagnostics (worker backlog, sizings published, frames kept) and the
    inverse-dynamics node's frames held back from the gait and sizing nodes.
    """
    keep = ("backlog", "sizings", "frames kept", "cycles")
    return {k: v for k, v in diag.items()
            if (k.startswith("exo_actuator_sizing") and any(w in k for w in keep))
            or "frames held" in k}  # fmt: skip


def suite_inputs(diag: dict[str, str]) -> dict[str, str]:
    """The suite's input counts from its last /diagnostics: received, and rejected (lost
    samples included) per topic, since it started.
    """
    return {k: v for k, v in diag.items() if k.endswith((" received", " rejected"))}


def proc_rss_mb(pids: list[int]) -> float:
    """Resident set size of processes, summed (MB)."""
    total = 0.0
    for pid in pids:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                total += int(line.split()[1]) / 1024
    return total


class Bench:
    """Publishers, the torque subscriber and the suite's diagnostics."""

    def __init__(
        self, context: Context, real_time_walk: bool = True, gait_latency: bool = False
    ) -> None:
        self.node = rclpy.create_node("exo_live_bench", context=context)
        self.executor = EventsExecutor(context=context)
        self.executor.add_node(self.node)
        self.real_time_walk = real_time_walk
        self._tpl: dict[float | None, dict[str, list[bytes]]] = {}
        self.pubs = {
            topic: self.node.create_publisher(
                Imu
                if topic.startswith("/imu/")
                else WrenchStamped
                if "forceplate" in topic
                else JointState,
                topic,
                sensor_qos(100),
            )
            for topic in INPUTS
        }
        self.latency: list[float] = []
        self.received = 0
        self.ticks_sent = 0  # over every run, warm-up included
        self.diag: dict[str, str] = {}
        self.node.create_subscription(
            JointState, topics.JOINT_TORQUES, self.on_torque, output_qos(1000), raw=True
        )
        self.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self.on_diag, 10)
        self.phase_latency: list[float] = []
        if gait_latency:  # a reader of every phase (delivering them costs the suite CPU)
            self.node.create_subscription(
                GaitPhase, topics.GAIT_PHASE, self.on_phase, output_qos(1000), raw=True
            )

    def on_phase(self, raw: bytes) -> None:
        """Record one gait-phase message's latency (arrival here - input stamp)."""
        self.phase_latency.append(stamp_age(raw))

    def templates(self, rate: float | None) -> dict[str, list[bytes]]:
        """The samples for ``rate`` (see :func:`templates`), built once per rate."""
        key = rate if self.real_time_walk else None
        if key not in self._tpl:
            self._tpl[key] = templates(key)
        return self._tpl[key]

    def on_torque(self, raw: bytes) -> None:
        """Record one torque message's latency."""
        self.latency.append(stamp_age(raw))
        self.received += 1

    def on_diag(self, msg: DiagnosticArray) -> None:
        """Keep the suite's latest diagnostic values."""
        for s in msg.status:
            for kv in s.values:
                self.diag[f"{s.name}/{kv.key}"] = kv.value

    def spin_until(self, t_end: float) -> None:
        """Process callbacks until monotonic time ``t_end``."""
        while (left := t_end - time.monotonic()) > 0:
            self.executor.spin_once(timeout_sec=left)

    def wait_matched(self, timeout: float = 30.0) -> bool:
        """Wait for the suite's subscriptions and torque publisher."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if all(
                p.get_subscription_count() for p in self.pubs.values()
            ) and self.node.count_publishers(topics.JOINT_TORQUES):
                return True
            self.spin_until(time.monotonic() + 0.1)
        return False

    def run(
        self, rate: float, seconds: float, pids: list[int], sample_every: float = 5.0
    ) -> dict:
        """Publish at ``rate`` for ``seconds``; return the measurements (CPU and RSS summed
        over the suite processes ``pids``).
        """
        self.latency, self.received, self.phase_latency = [], 0, []
        period = 1.0 / rate
        n_ticks = int(seconds * rate)
        self.ticks_sent += n_ticks
        tpl = self.templates(rate)
        cycles = {k: len(v) for k, v in tpl.items()}
        kids = child_pids(pids)
        cpu0, wall0 = proc_cpu_seconds(pids), time.monotonic()
        kid_cpu0 = proc_cpu_seconds(kids)
        my_cpu0 = time.process_time()
        rcvbuf0 = udp_rcvbuf_errors()
        rss = [(0.0, proc_rss_mb(pids))]
        kid_rss = [(0.0, proc_rss_mb(kids))]
        steal = [(0.0, steal_seconds())]
        cpu_samples = [(0.0, cpu0)]
        late = 0
        start = time.monotonic() + 0.01
        wall_ns0 = time.time_ns()
        next_rss = sample_every
        for k in range(n_ticks):
            target = start + k * period
            if time.monotonic() > target + period:
                late += 1
            self.spin_until(target)
            ns = time.time_ns()
            for topic, pub in self.pubs.items():
                pub.publish(stamped(tpl[topic][k % cycles[topic]], ns))
            if k * period >= next_rss:
                rss.append((k * period, proc_rss_mb(pids)))
                kid_rss.append((k * period, proc_rss_mb(kids)))
                steal.append((k * period, steal_seconds()))
                cpu_samples.append((k * period, proc_cpu_seconds(pids)))
                next_rss += sample_every
        self.spin_until(time.monotonic() + 1.0)  # drain
        wall_ns = (wall_ns0, time.time_ns())
        wall = time.monotonic() - wall0
        cpu = proc_cpu_seconds(pids) - cpu0
        kid_cpu = proc_cpu_seconds(kids) - kid_cpu0
        rss.append((seconds, proc_rss_mb(pids)))
        kid_rss.append((seconds, proc_rss_mb(kids)))
        steal.append((seconds, steal_seconds()))
        cpu_samples.append((seconds, cpu + cpu0))
        rcvbuf1 = udp_rcvbuf_errors()
        lat = np.array(self.latency) * 1e3
        phase = np.array(self.phase_latency) * 1e3
        return {
            "load_avg_1min_end": os.getloadavg()[0],
            "rate_hz": rate,
            "seconds": seconds,
            "wall_ns": wall_ns,
            "sent": n_ticks,
            "received": self.received,
            "dropped": n_ticks - self.received,
            "torques_per_s": self.received / seconds,
            "input_msgs_per_s": rate * len(self.pubs),
            "p50_ms": float(np.percentile(lat, 50)) if lat.size else None,
            "p99_ms": float(np.percentile(lat, 99)) if lat.size else None,
            # arrival of /exo/gait_phase here (--gait-latency): p50, p99, max ms, count
            "phase_arrival_ms": [
                *(float(np.percentile(phase, q)) for q in (50, 99)), float(phase.max()), phase.size
            ]
            if phase.size
            else None,
            "max_ms": float(lat.max()) if lat.size else None,
            "suite_cpu_percent": 100 * cpu / wall,
            "bench_cpu_percent": 100 * (time.process_time() - my_cpu0) / wall,
            "worker_cpu_percent": 100 * kid_cpu / wall,  # the sizing worker, not in suite's
            "worker_rss_mb": kid_rss,
            "ticks_late": late,
            # % of the machine's CPU time taken by the hypervisor, per sample interval
            "steal_percent": [
                (t1, 100 * (s1 - s0) / max(t1 - t0, 1e-9) / (os.cpu_count() or 1))
                for (t0, s0), (t1, s1) in itertools.pairwise(steal)
            ],
            # the suite's CPU per sample interval: the same work costs more when the host is slow
            "suite_cpu_percent_windows": [
                (t1, 100 * (c1 - c0) / max(t1 - t0, 1e-9))
                for (t0, c0), (t1, c1) in itertools.pairwise(cpu_samples)
            ],
            "steal_percent_run": 100 * (steal[-1][1] - steal[0][1]) / wall / (os.cpu_count() or 1),
            "bench_gc": dict(BENCH_GC.values()),
            "udp_rcvbuf_errors": None if rcvbuf0 is None else rcvbuf1 - rcvbuf0,
            "rss_mb": rss,
        }


def start_suite(
    executor: str,
    hop: str = "direct",
    nodes: str | None = None,
    network: str = "loopback",
    params: tuple[str, ...] = (),
) -> tuple[subprocess.Popen, Path]:
    """``exo run`` on a Kalman copy of the demo config, IMUs monitored, the inverse-dynamics
    node logging (publish time, stamp) of every torque to ``<tmp>/latency.bin`` (``<tmp>`` on
    ``/dev/shm`` when it exists); ``params``: more ``node:name:=value`` parameters.
    """
    cfg = yaml.safe_load((ROOT / "config" / "demo.yaml").read_text())
    cfg["kinematics"]["filter"] = "kalman"
    # tmpfs when there is one: the suite writes its latency log from the torque path, and a
    # write() into a disk file's page cache can block while the disk writes back
    shm = Path("/dev/shm")
    tmp = Path(tempfile.mkdtemp(prefix="exo_bench_", dir=shm if shm.is_dir() else None))
    path = tmp / "bench.yaml"
    path.write_text(yaml.safe_dump(cfg))
    imus = "[" + ",".join(IMUS) + "]"
    cmd = [
        sys.executable,
        "-m",
        "exo_cli.main",
        "run",
        "--config",
        str(path),
        "--executor",
        executor,
        "--hop",
        hop,
        "--network",
        network,
        *(["--nodes", nodes] if nodes else []),
        "--ros-args",
        "-p",
        f"exo_joint_state:monitored_imus:={imus}",
        "-p",
        f"exo_inverse_dynamics:latency_log:={tmp / LATENCY_LOG}",
        *(a for p in params for a in ("-p", p)),
        "--log-level",
        "warn",
    ]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env)
    return proc, tmp


def add_publication_latency(results: dict, logs: list[Path]) -> None:
    """Add the stamp-to-publication latency of each run (p50/p99/max ms) from the suite's
    ``latency_log`` records whose publish time falls in the run's wall-clock window.
    """
    recs = [np.fromfile(f, dtype="<i8").reshape(-1, 2) for f in logs if f.exists()]
    if not recs:
        return
    rec = np.concatenate(recs)
    for r in [*results["runs"], *([results["soak"]] if results["soak"] else [])]:
        t0, t1 = r["wall_ns"]
        sel = (rec[:, 0] >= t0) & (rec[:, 0] <= t1)
        lat = (rec[sel, 0] - rec[sel, 1]) * 1e-6
        if lat.size:
            r["pub_count"] = int(lat.size)
            r["pub_p50_ms"], r["pub_p99_ms"] = (float(np.percentile(lat, q)) for q in (50, 99))
            r["pub_max_ms"] = float(lat.max())


def table(rows: list[dict]) -> str:
    """Markdown table of the runs."""
    head = (
        "| rate Hz | in msgs/s | s | sent | torques | dropped | p50 ms | p99 ms | max ms "
        "| suite CPU % | RSS MB start->end | load 1 min |\n|" + "---|" * 12
    )
    return "\n".join(
        [
            head,
            *(
                f"| {r['rate_hz']:.0f} | {r['input_msgs_per_s']:.0f} | {r['seconds']:.0f} | "
                f"{r['sent']} | {r['received']} | {r['dropped']} | "
                f"{r['p50_ms'] or float('nan'):.2f} | {r['p99_ms'] or float('nan'):.2f} | "
                f"{r['max_ms'] or float('nan'):.2f} | {r['suite_cpu_percent']:.0f} | "
                f"{r['rss_mb'][0][1]:.0f}->{r['rss_mb'][-1][1]:.0f} | "
                f"{r['load_avg_1min_end']:.2f} |"
                for r in rows
            ),
        ]
    )


def main() -> int:
    """Run the benchmark."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rates", type=float, nargs="+", default=[200, 500, 1000])
    ap.add_argument("--seconds", type=float, default=20.0, help="per rate")
    ap.add_argument(
        "--soak", type=float, default=600.0, help="s at the highest rate that held (0: none)"
    )
    ap.add_argument(
        "--soak-rate", type=float, help="Hz of the soak (default: the highest rate that held)"
    )
    ap.add_argument("--executor", choices=("events", "single"), default="events")
    ap.add_argument(
        "--hop",
        choices=("direct", "dds"),
        default="direct",
        help="estimate -> inverse dynamics in-process (default) or over DDS",
    )
    ap.add_argument("--nodes", help="suite subset for exo run --nodes (default: all four)")
    ap.add_argument(
        "--processes",
        type=int,
        choices=(1, 2),
        default=1,
        help="2: joint-state and inverse-dynamics nodes in two exo run processes (DDS hop)",
    )
    ap.add_argument(
        "--p99-ms", type=float, default=2.0, help="a rate holds with no drop and p99 below this"
    )
    ap.add_argument(
        "--pin",
        action="store_true",
        help="pin suite process k to CPU k (os.sched_setaffinity); the bench is not pinned",
    )
    ap.add_argument(
        "--shm",
        action="store_true",
        help="bench and suite on config/fastdds_localhost_shm.xml (shared memory + loopback "
        "UDP) instead of the loopback-only UDP profile",
    )
    ap.add_argument(
        "--bench-nice",
        type=int,
        default=0,
        help="niceness of this load generator (set after the suite starts, so the suite keeps "
        "0): sensors run on their own hardware in a real rig; here they share the suite's cores",
    )
    ap.add_argument(
        "--demo-frames",
        action="store_true",
        help="send the demo bag's 100 Hz frames one per tick at every rate (the walk then runs "
        "rate/100 times too fast; the bench before session 6) instead of a synthetic walk "
        "sampled at the tick rate",
    )
    ap.add_argument(
        "--suite-param",
        action="append",
        default=[],
        metavar="NODE:NAME:=VALUE",
        help="a parameter for exo run (--ros-args -p), e.g. "
        "exo_inverse_dynamics:hold_frames_after:=0.0; repeatable",
    )
    ap.add_argument(
        "--gait-latency",
        action="store_true",
        help="also subscribe /exo/gait_phase and report its arrival latency (delivering every "
        "phase to a reader costs the suite more CPU than in the default runs)",
    )
    ap.add_argument("--out", help="write the results as JSON here")
    ap.add_argument(
        "--latency-out",
        help="save the suite's (publish time ns, input stamp ns) records here (.npy, int64)",
    )
    args = ap.parse_args()
    # before rclpy.init (Fast DDS reads the profile then); the suite gets --network to match
    profile = configure_loopback(profile=SHM_PROFILE if args.shm else None)
    network = "shm" if args.shm else "loopback"
    if args.processes == 2:
        args.hop, args.nodes = "dds", "joint_state,inverse_dynamics"
        started = [
            start_suite(args.executor, "dds", n, network, tuple(args.suite_param))
            for n in args.nodes.split(",")
        ]
    else:
        started = [
            start_suite(args.executor, args.hop, args.nodes, network, tuple(args.suite_param))
        ]
    procs = [p for p, _ in started]
    pids = [p.pid for p in procs]
    if args.pin:
        for k, pid in enumerate(pids):
            os.sched_setaffinity(pid, {k % (os.cpu_count() or 1)})
    if args.bench_nice:
        os.nice(args.bench_nice)  # before rclpy.init: the DDS threads inherit it
    context = Context()
    rclpy.init(context=context)
    bench = Bench(context, real_time_walk=not args.demo_frames, gait_latency=args.gait_latency)
    freeze_startup()  # the load generator's own collections must not stall its ticks
    results: dict = {
        "executor": args.executor,
        "hop": args.hop,
        "nodes": args.nodes or "all",
        "processes": args.processes,
        "pinned": args.pin,
        "dds_profile": profile.name,
        "bench_nice": os.getpriority(os.PRIO_PROCESS, 0),
        "runs": [],
        "soak": None,
        "cpus": os.cpu_count(),
        "walk": "demo bag frames, one per tick" if args.demo_frames else "real time",
        "suite_params": args.suite_param,
    }
    try:
        if not bench.wait_matched():
            print("suite did not come up", file=sys.stderr)
            return 1
        for rate in {100.0, *args.rates, args.soak_rate or max(args.rates)}:
            bench.templates(rate)  # synthesized (once per rate) before any timed run
        bench.run(100, 2.0, pids)  # warm-up
        held = None
        for rate in args.rates:
            r = bench.run(rate, args.seconds, pids)
            r["suite_inputs"] = suite_inputs(bench.diag)
            r["suite_gc"] = {k: v for k, v in bench.diag.items() if "/gc " in k}
            r["suite_sizing"] = sizing_diag(bench.diag)
            results["runs"].append(r)
            print(
                table([r]).splitlines()[-1],
                f"bench CPU {r['bench_cpu_percent']:.0f}%, CPU steal "
                f"{r['steal_percent_run']:.1f}%, sizing worker CPU "
                f"{r['worker_cpu_percent']:.0f}% RSS {r['worker_rss_mb'][-1][1]:.0f} MB, "
                f"sizing {r['suite_sizing']}, "
                f"gait phase arrival p50/p99/max ms, n {r['phase_arrival_ms']}, "
                f"late ticks {r['ticks_late']}, bench {r['bench_gc']}, UDP receive-buffer drops "
                f"{r['udp_rcvbuf_errors']}, suite received {r['suite_inputs']}, "
                f"{r['suite_gc']}",
                flush=True,
            )
            if r["dropped"] == 0 and (r["p99_ms"] or 1e9) <= args.p99_ms:
                held = rate
        print(table(results["runs"]))
        if args.soak > 0:
            rate = args.soak_rate or held or min(args.rates)
            soak = bench.run(rate, args.soak, pids, sample_every=30.0)
            rss = np.array(soak["rss_mb"])
            soak["rss_slope_mb_per_min"] = float(np.polyfit(rss[:, 0], rss[:, 1], 1)[0] * 60)
            soak["suite_gc"] = {k: v for k, v in bench.diag.items() if "/gc " in k}
            soak["suite_sizing"] = sizing_diag(bench.diag)
            soak["suite_inputs"] = suite_inputs(bench.diag)
            soak["ticks_sent_total"] = bench.ticks_sent
            results["soak"] = soak
            print(f"\nsoak at {rate:.0f} Hz for {args.soak:.0f} s:")
            print(table([soak]))
            print(
                f"RSS slope {soak['rss_slope_mb_per_min']:.3f} MB/min; samples "
                + ", ".join(f"{t:.0f}s:{m:.1f}" for t, m in soak["rss_mb"])
            )
            print(f"suite garbage collector: {soak['suite_gc']}")
            print(
                f"suite inputs since it started ({bench.ticks_sent} ticks sent, each topic once "
                f"a tick): {soak['suite_inputs']}"
            )
            print(
                f"CPU steal {soak['steal_percent_run']:.1f}% of the machine; per 30 s: "
                + ", ".join(f"{t:.0f}s:{x:.1f}" for t, x in soak["steal_percent"])
            )
            print(
                "suite CPU % per 30 s: "
                + ", ".join(f"{t:.0f}s:{x:.0f}" for t, x in soak["suite_cpu_percent_windows"])
            )
            print(
                f"sizing worker: CPU {soak['worker_cpu_percent']:.0f}%, RSS MB "
                + ", ".join(f"{t:.0f}s:{m:.1f}" for t, m in soak["worker_rss_mb"])
                + f"; {soak['suite_sizing']}"
            )
    finally:
        bench.node.destroy_node()
        rclpy.shutdown(context=context)
        codes: list[int | str] = []
        for proc in procs:
            proc.send_signal(signal.SIGINT)
        for proc in procs:
            try:
                codes.append(proc.wait(10))
            except subprocess.TimeoutExpired:
                proc.kill()
                codes.append("killed")
        results["suite_exit_code"] = codes[0] if len(codes) == 1 else codes
        logs = [tmp / LATENCY_LOG for _, tmp in started]
        add_publication_latency(results, logs)
        if args.latency_out:
            recs = [np.fromfile(f, dtype="<i8").reshape(-1, 2) for f in logs if f.exists()]
            np.save(args.latency_out, np.concatenate(recs) if recs else np.zeros((0, 2), int))
        if args.out:
            Path(args.out).write_text(json.dumps(results, indent=1))
        for _, tmp in started:
            for f in tmp.iterdir():
                f.unlink()
            tmp.rmdir()
    print(f"suite exit code: {results['suite_exit_code']}")
    runs = [*results["runs"], *([results["soak"]] if results["soak"] else [])]
    print("\ninput stamp -> torque publication (the suite's own log, no return hop):")
    print("| rate Hz | s | torques | p50 ms | p99 ms | max ms |\n|---|---|---|---|---|---|")
    for r in runs:
        if "pub_p99_ms" in r:
            print(
                f"| {r['rate_hz']:.0f} | {r['seconds']:.0f} | {r['pub_count']} | "
                f"{r['pub_p50_ms']:.2f} | {r['pub_p99_ms']:.2f} | {r['pub_max_ms']:.2f} |"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
