"""ROS 2 over DDS: wire format against rosbags' CDR, shipped .msg files, publish/subscribe across processes."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("cyclonedds")
pytest.importorskip("rosbags")

from parc.errors import SourceError
from parc.ros.dds import participant, qos
from parc.ros.idl import idl_types
from parc.ros.names import dds_topic, dds_type_name
from parc.sinks.ros2 import MSG_DIR, PKG_DIR, export_msgs_package
from parc.sources.ros2 import Ros2ImageSource


def _typestore() -> object:
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    types: dict[str, object] = {}
    for p in sorted(MSG_DIR.glob("*.msg")):
        types.update(get_types_from_msg(p.read_text(), f"parc_msgs/msg/{p.stem}"))
    ts.register(types)
    return ts


def test_names_follow_ros2_conventions() -> None:
    assert dds_topic("/parc/goal_belief") == "rt/parc/goal_belief"
    assert dds_topic("camera//color/image_raw/") == "rt/camera/color/image_raw"
    assert dds_type_name("parc_msgs/msg/GoalBelief") == "parc_msgs::msg::dds_::GoalBelief_"
    ty = idl_types()
    assert ty.Image.__idl_typename__.replace(".", "::") == "sensor_msgs::msg::dds_::Image_"


def test_cdr_matches_the_ros2_definitions() -> None:
    """Every IDL type serialises to exactly the bytes ROS 2 (rosbags' CDR) gives for the .msg definition."""
    ts = _typestore()
    ty = idl_types()
    h = ty.Header(stamp=ty.Time(sec=12, nanosec=345), frame_id="parc")
    ap = [ty.ActionProbability(action="Hold(mug)", probability=0.25), ty.ActionProbability(action="x", probability=1.0)]
    samples = {
        "parc_msgs/msg/GoalBelief": ty.GoalBelief(
            header=h,
            n_observations=3,
            top_goal="Tea",
            goals=[ty.GoalProbability(goal="Tea", probability=0.75), ty.GoalProbability(goal="Cof", probability=0.25)],
            next_actions=ap,
            next_symbols=ap[:1],
            flags=["rebuilt", "finished"],
        ),
        "parc_msgs/msg/NextAction": ty.NextAction(
            header=h, action="Hold(mug)", probability=0.25, goal="Tea", alternatives=ap
        ),
        "parc_msgs/msg/Activity": ty.Activity(
            header=h,
            symbol="Hold(mug)",
            confidence=0.5,
            start=ty.Time(sec=1, nanosec=2),
            end=ty.Time(sec=3, nanosec=4),
            frame_start=-1,
            frame_end=7,
        ),
        "sensor_msgs/msg/Image": ty.Image(
            header=h, height=2, width=3, encoding="16UC1", is_bigendian=0, step=6, data=bytes(range(12))
        ),
        "sensor_msgs/msg/CameraInfo": ty.CameraInfo(
            header=h,
            height=480,
            width=640,
            distortion_model="plumb_bob",
            d=[0.1, 0.0, 0.0, 0.0, 0.0],
            k=[600.0, 0, 320, 0, 600, 240, 0, 0, 1],
            r=[1.0, 0, 0, 0, 1, 0, 0, 0, 1],
            p=[600.0, 0, 320, 0, 0, 600, 240, 0, 0, 0, 1, 0],
            binning_x=0,
            binning_y=0,
            roi=ty.RegionOfInterest(x_offset=0, y_offset=0, height=0, width=0, do_rectify=False),
        ),
    }
    for msgtype, sample in samples.items():
        raw = sample.serialize()
        assert raw[:2] == b"\x00\x01", msgtype  # CDR little-endian, as ROS 2 uses
        decoded = ts.deserialize_cdr(raw, msgtype)  # type: ignore[attr-defined]
        again = ts.serialize_cdr(decoded, msgtype)  # type: ignore[attr-defined]
        assert bytes(again) == bytes(raw), msgtype
    dec = ts.deserialize_cdr(samples["parc_msgs/msg/GoalBelief"].serialize(), "parc_msgs/msg/GoalBelief")  # type: ignore[attr-defined]
    assert [g.goal for g in dec.goals] == ["Tea", "Cof"] and dec.flags == ["rebuilt", "finished"]


def test_shipped_package_matches_the_msg_files(tmp_path: Path) -> None:
    msgs = sorted(p.name for p in MSG_DIR.glob("*.msg"))
    assert msgs == ["ActionProbability.msg", "Activity.msg", "GoalBelief.msg", "GoalProbability.msg", "NextAction.msg"]
    cmake = (PKG_DIR / "CMakeLists.txt").read_text()
    assert "<name>parc_msgs</name>" in (PKG_DIR / "package.xml").read_text()
    for name in msgs:
        assert f'"msg/{name}"' in cmake
    out = export_msgs_package(tmp_path)
    assert sorted(p.name for p in (out / "msg").iterdir()) == msgs


PUBLISHER = textwrap.dedent(
    """
    import sys, time
    import numpy as np
    from parc.events import FrameResult
    from parc.frames import CameraIntrinsics, Frame
    from parc.perception.types import Detections, Observation
    from parc.recognition.belief import GoalBelief
    from parc.ros.camera import Ros2ImagePublisher
    from parc.sinks.ros2 import Ros2Sink

    domain = int(sys.argv[1])
    images = Ros2ImagePublisher(domain, loopback=True)
    sink = Ros2Sink(domain, loopback=True)
    if not (images.wait_for_subscribers(20) and sink.wait_for_subscribers(20)):
        sys.exit(3)
    rng = np.random.default_rng(7)
    for i in range(4):
        f = Frame(rng.integers(0, 256, (24, 32, 3), dtype=np.uint8), rng.integers(0, 9000, (24, 32), dtype=np.uint16),
                  timestamp_ns=5 * 10**9 + i * 10**8, index=i, intrinsics=CameraIntrinsics.default(32, 24))
        images.publish(f)
        b = GoalBelief(("Tea", "Coffee"), (0.5 + 0.1 * i, 0.5 - 0.1 * i), (("Hold(mug)", 0.6),), n_observations=i + 1)
        sink.write(FrameResult(f, Detections.empty(), activity=Observation("Hold(mug)", i, i + 1), belief=b))
        time.sleep(0.05)
    images.close()
    sink.close()
    time.sleep(1.0)
    """
)


@pytest.mark.dds
def test_publish_subscribe_between_processes_on_loopback() -> None:
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic

    domain = 150 + os.getpid() % 80  # away from 0 and from other test runs
    ty = idl_types()
    src = Ros2ImageSource(domain, loopback=True, first_timeout_s=25, idle_timeout_s=2.0, max_frames=4)
    with src:
        part = participant(domain, None, True)
        q = qos(reliable=True, transient=True, depth=10)
        beliefs = DataReader(part, Topic(part, dds_topic("/parc/goal_belief"), ty.GoalBelief), q)
        nexts = DataReader(part, Topic(part, dds_topic("/parc/next_action"), ty.NextAction), q)
        acts = DataReader(part, Topic(part, dds_topic("/parc/activity"), ty.Activity), q)
        proc = subprocess.Popen([sys.executable, "-c", PUBLISHER, str(domain)])
        try:
            frames = list(src)
            got_b: list[object] = []
            deadline = time.monotonic() + 10
            while len(got_b) < 4 and time.monotonic() < deadline:
                got_b += beliefs.take(N=10)
                time.sleep(0.05)
            got_n, got_a = nexts.take(N=10), acts.take(N=10)
        finally:
            try:
                proc.wait(30)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(5)
    assert proc.returncode == 0
    rng = np.random.default_rng(7)
    assert len(frames) == 4
    for i, f in enumerate(frames):
        c = rng.integers(0, 256, (24, 32, 3), dtype=np.uint8)
        d = rng.integers(0, 9000, (24, 32), dtype=np.uint16)
        assert np.array_equal(f.color, c) and f.depth is not None and np.array_equal(f.depth, d)
        assert f.timestamp_ns == 5 * 10**9 + i * 10**8
    assert frames[-1].intrinsics is not None and frames[-1].intrinsics.width == 32
    assert [b.n_observations for b in got_b] == [1, 2, 3, 4]  # type: ignore[attr-defined]
    assert got_b[-1].top_goal == "Tea" and got_b[-1].goals[0].probability == pytest.approx(0.8)  # type: ignore[attr-defined]
    assert [n.action for n in got_n] == ["Hold(mug)"] * 4
    assert [a.symbol for a in got_a] == ["Hold(mug)"] * 4


@pytest.mark.dds
def test_no_publisher_times_out_with_a_clear_message() -> None:
    domain = 150 + (os.getpid() + 40) % 80
    with (
        Ros2ImageSource(domain, loopback=True, first_timeout_s=0.5) as src,
        pytest.raises(SourceError, match=r"no image on /camera/color/image_raw .* within 0.5 s"),
    ):
        list(src)


def _own_udp_sockets() -> dict[str, tuple[str, int, bytes]]:
    """This process's UDP sockets, read from /proc: inode → (bound IPv4/IPv6 address, port, SO_BINDTODEVICE)."""
    import socket
    import struct

    fds = {}
    for entry in Path("/proc/self/fd").iterdir():
        try:
            target = str(entry.readlink())
        except OSError:
            continue
        if target.startswith("socket:["):
            fds[target[8:-1]] = int(entry.name)
    out = {}
    for table in ("/proc/net/udp", "/proc/net/udp6"):
        if not Path(table).exists():
            continue
        for line in Path(table).read_text().splitlines()[1:]:
            cols = line.split()
            if cols[9] not in fds:
                continue
            addr, port = cols[1].split(":")
            if len(addr) == 8:
                ip = socket.inet_ntoa(struct.pack("<I", int(addr, 16)))
            else:
                ip = "::1" if addr == "00000000000000000000000001000000" else ("::" if set(addr) == {"0"} else addr)
            with socket.socket(fileno=os.dup(fds[cols[9]])) as dup:
                device = dup.getsockopt(socket.SOL_SOCKET, socket.SO_BINDTODEVICE, 16).rstrip(b"\0")
            out[cols[9]] = (ip, int(port, 16), device)
    return out


@pytest.mark.dds
@pytest.mark.skipif(not Path("/proc/net/udp").exists(), reason="reads the sockets from Linux's /proc")
def test_loopback_sink_binds_loopback_only(capsys: pytest.CaptureFixture[str]) -> None:
    """Every UDP socket the loopback sink opens is bound to 127.0.0.1 or restricted to the lo device."""
    from parc.sinks.ros2 import Ros2Sink

    domain = 150 + (os.getpid() + 30) % 80  # a domain no other test of this process opens
    before = set(_own_udp_sockets())
    sink = Ros2Sink(domain, loopback=True)
    try:
        opened = {k: v for k, v in _own_udp_sockets().items() if k not in before}
        err = capsys.readouterr().err
    finally:
        sink.close()
    assert opened, "the participant opened no UDP socket"
    for ip, port, device in opened.values():
        assert ip.startswith("127.") or ip == "::1" or device == b"lo", (ip, port, device)
    ports = {port for _, port, _ in opened.values()}
    assert not ports & {7400 + 250 * domain, 7401 + 250 * domain}  # no multicast discovery / data sockets
    assert f"ROS 2 sink on DDS domain {domain}: loopback only" in err and "no multicast" in err
    assert sink.reach is not None and sink.reach.loopback_only and not sink.reach.multicast


@pytest.mark.dds
def test_loopback_is_refused_on_a_domain_already_open_otherwise() -> None:
    from parc.errors import SinkError
    from parc.ros.dds import loopback_config

    domain = 150 + (os.getpid() + 60) % 80
    participant(domain, loopback_config(), False)  # loopback interface, but sockets open to every interface
    with pytest.raises(SinkError, match=rf"DDS domain {domain}: loopback=true, but this process already uses"):
        participant(domain, None, True, error=SinkError)


def test_reach_in_words() -> None:
    from parc.ros.reach import Reach, UdpSocket

    lan = [
        UdpSocket("1", 3, "0.0.0.0", 7400, None),
        UdpSocket("2", 4, "0.0.0.0", 7401, None),
        UdpSocket("3", 5, "0.0.0.0", 7410, None),
        UdpSocket("4", 6, "192.0.2.9", 50000, None),
    ]
    r = Reach.of(0, lan, multicast_ports=(7400, 7401))
    assert r.multicast and not r.loopback_only and r.send_from == ("192.0.2.9",)
    text = r.describe()
    assert "DDS domain 0" in text and "7400, 7401, 7410 of every interface" in text and "multicast on" in text
    assert "reachable from the network" in text
    lo = [UdpSocket("5", 3, "0.0.0.0", 7660, "lo"), UdpSocket("6", 4, "127.0.0.1", 40000, None)]
    r = Reach.of(1, lo, multicast_ports=(7650, 7651))
    assert r.loopback_only and "loopback only" in r.describe() and "no multicast" in r.describe()
    assert "not inspected" in Reach.of(2, [], multicast_ports=(7900, 7901)).describe()


@pytest.mark.dds
@pytest.mark.skipif(not Path("/proc/net/udp").exists(), reason="reads the sockets from Linux's /proc")
def test_ros_localhost_only_environment_means_loopback(monkeypatch: pytest.MonkeyPatch) -> None:
    from parc.ros.dds import domain_reach

    monkeypatch.delenv("CYCLONEDDS_URI", raising=False)
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    domain = 150 + (os.getpid() + 50) % 80  # a domain no other test of this process opens
    participant(domain)
    reach = domain_reach(domain)
    assert reach is not None and reach.loopback_only and not reach.multicast
