"""The host-only shared-memory profile (``config/fastdds_localhost_shm.xml``, ``--network
shm``): its transports, and that data between two processes then goes through shared memory
while the receiver's RTPS ports stay on 127.0.0.1.
"""

from __future__ import annotations

import os
import random
import subprocess
import sys
import textwrap
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from exo_msgs_py import dds

NS = {"f": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}
N = 2000
PAYLOAD = 5000  # bytes of each message's string

PEER = textwrap.dedent(
    """
    import sys, time
    import rclpy
    from rclpy.context import Context
    from rclpy.duration import Duration
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String
    from exo_msgs_py.dds import configure_loopback
    from pathlib import Path
    configure_loopback(profile=Path(sys.argv[2]))
    role, n = sys.argv[1], int(sys.argv[3])
    ctx = Context(); rclpy.init(context=ctx)
    node = rclpy.create_node("exo_shm_" + role, context=ctx)
    ex = SingleThreadedExecutor(context=ctx); ex.add_node(node)
    # reliable, a queue for the whole burst: an exact count needs no pacing and no settling
    qos = QoSProfile(depth=n, reliability=ReliabilityPolicy.RELIABLE)
    if role == "sub":
        got = []
        node.create_subscription(String, "/test/shm", got.append, qos)
        end = time.monotonic() + 60  # a generous timeout; the loop ends on the count
        while len(got) < n and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.1)
        import os
        links = []
        for f in os.listdir("/proc/self/fd"):
            try:
                links.append(os.readlink(f"/proc/self/fd/{f}"))
            except OSError:  # the listing's own descriptor, closed by now
                pass
        inodes = {ln[8:-1] for ln in links if ln.startswith("socket:[")}
        fixed = set()  # (address, port) of this process's UDP sockets on RTPS ports
        for line in Path("/proc/net/udp").read_text().splitlines()[1:]:
            fields = line.split()
            address, port = fields[1].split(":")
            if fields[9] in inodes and int(port, 16) < 32768:
                fixed.add(address)
        print("received", len(got), ",".join(sorted(fixed)), flush=True)
    else:
        pub = node.create_publisher(String, "/test/shm", qos)
        end = time.monotonic() + 60
        while not pub.get_subscription_count() and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        print("start", flush=True)
        sys.stdin.readline()
        msg = String(data="x" * int(sys.argv[4]))
        for _ in range(n):
            pub.publish(msg)
        acked = pub.wait_for_all_acked(Duration(seconds=60))  # every sample delivered
        print("done" if acked else "not acked", flush=True)
        sys.stdin.readline()
    rclpy.shutdown(context=ctx)
    """
)

DRIVER = textwrap.dedent(
    """
    # Runs in a network namespace of its own (unshare -rn): its loopback interface then
    # carries this exchange's traffic alone, not the machine's.
    import subprocess, sys
    from pathlib import Path
    peer, profile, n, size = sys.argv[1:5]
    subprocess.run(["ip", "link", "set", "lo", "up"], check=True)

    def lo_bytes():  # bytes received on the namespace's loopback, /proc/net/dev
        for line in Path("/proc/net/dev").read_text().splitlines()[2:]:
            name, fields = line.split(":", 1)
            if name.strip() == "lo":
                return int(fields.split()[0])
        raise AssertionError("no lo in /proc/net/dev")

    cmd = [sys.executable, "-c", peer]
    sub = subprocess.Popen([*cmd, "sub", profile, n, size], stdout=subprocess.PIPE, text=True)
    pub = subprocess.Popen([*cmd, "pub", profile, n, size], stdin=subprocess.PIPE,
                           stdout=subprocess.PIPE, text=True)
    try:
        assert pub.stdout.readline().strip() == "start"
        before = lo_bytes()
        pub.stdin.write("\\n")
        pub.stdin.flush()
        assert pub.stdout.readline().strip() == "done"
        during = lo_bytes() - before
        pub.stdin.write("\\n")
        pub.stdin.flush()
        line = sub.stdout.readline().split()
        assert pub.wait(60) == 0
        assert sub.wait(60) == 0
    finally:
        for p in (pub, sub):
            if p.poll() is None:
                p.kill()
    print(line[1], during, line[2], flush=True)
    """
)


def _own_network_namespace() -> bool:
    """Whether this host lets an unprivileged process have a network namespace."""
    try:
        done = subprocess.run(["unshare", "-rn", "ip", "link", "set", "lo", "up"],
                              capture_output=True, timeout=30, check=False)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return done.returncode == 0


def _exchange(profile: Path) -> tuple[int, int, str]:
    """(messages received, bytes through the loopback of the exchange's own network
    namespace during the burst, the receiver's addresses on RTPS ports, hex) for ``N`` messages from
    one process to another, both on ``profile``.
    """
    root = str(Path(__file__).resolve().parents[2])
    env = {
        **os.environ,
        "PYTHONPATH": root,
        "ROS_DOMAIN_ID": str(random.SystemRandom().randint(0, 100)),  # ports below 32768
    }
    done = subprocess.run(
        ["unshare", "-rn", sys.executable, "-c", DRIVER, PEER, str(profile), str(N),
         str(PAYLOAD)],
        env=env, capture_output=True, text=True, timeout=300, check=False,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    received, during, listening = done.stdout.split()
    return int(received), int(during), listening


def test_shm_profile_is_host_only():
    root = ET.parse(dds.SHM_PROFILE).getroot()
    kinds = {
        d.find("f:transport_id", NS).text: d.find("f:type", NS).text
        for d in root.findall(".//f:transport_descriptor", NS)
    }
    assert kinds == {"exo_shm": "SHM", "exo_udpv4_loopback": "UDPv4"}
    assert [a.text for a in root.findall(".//f:interfaceWhiteList/f:address", NS)] == [
        "127.0.0.1"
    ]
    participant = root.find("f:participant", NS)
    assert participant.get("is_default_profile") == "true"
    assert participant.find("f:rtps/f:useBuiltinTransports", NS).text == "false"
    used = [t.text for t in participant.findall("f:rtps/f:userTransports/f:transport_id", NS)]
    assert used == ["exo_shm", "exo_udpv4_loopback"]
    peers = participant.findall(".//f:builtin//f:udpv4/f:address", NS)
    assert [a.text for a in peers] == ["127.0.0.1", "127.0.0.1"]  # discovery on loopback


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/net/snmp").exists(), reason="needs Linux /proc")
def test_shm_carries_the_data_and_udp_profile_does_not():
    """Counted in a network namespace of the exchange's own, so the machine's other traffic
    does not count. Over UDP (the control) every message's PAYLOAD bytes cross the loopback,
    so at least N x PAYLOAD bytes; with shared memory none do, and what is left (discovery,
    a fixed few hundred kB at most however large the messages, the reliable writer's
    heartbeats and the reader's acknowledgements) must stay under a tenth of that.
    """
    if not _own_network_namespace():
        pytest.skip("needs unshare -rn (a user and network namespace)")
    payload = N * PAYLOAD
    received, lo, listening = _exchange(dds.SHM_PROFILE)
    print(f"\nshm: {lo} bytes on the loopback for {payload} bytes of payload", end="")
    assert received == N
    assert lo < payload // 10, f"{lo} bytes on the loopback for {N} messages: not shared memory"
    assert listening == "0100007F"  # every RTPS port is bound to 127.0.0.1 only
    received, lo, _ = _exchange(dds.loopback_profile_path())  # control: the probe can fail
    print(f"; udp: {lo} bytes")
    assert received == N
    assert lo >= payload


@pytest.mark.slow
def test_exo_run_network_shm_starts_and_stops(tmp_path):
    root = Path(__file__).resolve().parents[2]
    env = {
        **os.environ,
        "PYTHONPATH": str(root),
        "ROS_DOMAIN_ID": str(random.SystemRandom().randint(0, 100)),
    }
    env.pop(dds.PROFILE_ENV, None)  # the child picks the profile from --network
    cmd = ["run", "--config", "config/demo.yaml", "--network", "shm", "--duration", "1"]
    out = subprocess.run(
        [sys.executable, "-m", "exo_cli.main", *cmd],
        check=False,
        cwd=root,
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stderr
    assert "exo suite running" in out.stdout + out.stderr
