"""Seeing the twin: one short ``crane-twin run --view`` watched by a real Foxglove WebSocket client,
its bag read back with rosbags (TF at the joint-state rate, every frame id in the tree, the seat's
chain equal to the simulator's seat pose), ``analyze``'s pose.png, and ``replay --view``.

The client is the ``websockets`` library speaking the Foxglove WebSocket protocol
(subprotocol ``foxglove.sdk.v1``): it reads serverInfo and advertise, subscribes, and decodes the
binary message frames (opcode 1, subscription id, log time, CDR payload) itself.
"""
import asyncio
import json
import logging
import os
import socket
import struct
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from crane_twin import kernels as K
from crane_twin.bag import open_bag
from crane_twin.bag.decode import decode_string, decode_tf_message
from crane_twin.bag.transforms import read_transforms
from crane_twin.model.arrays import build_arrays
from crane_twin.model.simulator import simulate
from crane_twin.view.server import SUBPROTOCOL

websockets = pytest.importorskip("websockets")

CLI = "import sys; from crane_twin.cli import main; sys.exit(main())"
CASE = "D1-F2-d20-F"
DURATION_S = 1.5
TS = get_typestore(Stores.ROS2_JAZZY)
WATCHED = ("/tf", "/tf_static", "/robot_description", "/crane/seat/imu", "/crane/markers")


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def cli(*args, timeout=300):
    return subprocess.Popen([sys.executable, "-c", CLI, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=dict(os.environ))


async def _watch(url, topics, deadline_s, enough):
    """Connect (retrying until the server is up), subscribe to ``topics`` as they are advertised,
    collect binary messages until ``enough`` {topic: count} is reached or the deadline passes."""
    end = time.monotonic() + deadline_s
    while True:
        try:
            ws = await websockets.connect(url, subprotocols=[SUBPROTOCOL], max_size=None)
            break
        except OSError:
            if time.monotonic() > end:
                raise
            await asyncio.sleep(0.1)
    info, channels, subscribed, got = None, {}, {}, {}
    async with ws:
        assert ws.subprotocol == SUBPROTOCOL
        while time.monotonic() < end:
            try:
                frame = await asyncio.wait_for(ws.recv(), max(0.05, end - time.monotonic()))
            except (TimeoutError, websockets.ConnectionClosed):
                break
            if isinstance(frame, str):
                op = json.loads(frame)
                if op["op"] == "serverInfo":
                    info = op
                elif op["op"] == "advertise":
                    new = []
                    for channel in op["channels"]:
                        channels[channel["id"]] = channel
                        if channel["topic"] in topics and channel["id"] not in subscribed.values():
                            subscribed[len(subscribed) + 1] = channel["id"]
                            new.append({"id": len(subscribed), "channelId": channel["id"]})
                    if new:
                        await ws.send(json.dumps({"op": "subscribe", "subscriptions": new}))
            elif frame[0] == 1:  # message data: subscription id (u32), log time (u64), payload
                sub, log_ns = struct.unpack_from("<IQ", frame, 1)
                topic = channels[subscribed[sub]]["topic"]
                got.setdefault(topic, []).append((log_ns, bytes(frame[13:])))
                if all(len(got.get(t, ())) >= n for t, n in enough.items()):
                    break
    return info, channels, got


def watch_in_thread(url, topics, deadline_s, enough):
    result = {}

    def run():
        try:
            result["value"] = asyncio.run(_watch(url, topics, deadline_s, enough))
        except BaseException as error:  # surfaced by the test
            result["error"] = error
    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    return thread, result


@pytest.fixture(scope="module")
def viewed_run(tmp_path_factory):
    """A short run with --view, watched live by the WebSocket client."""
    out = tmp_path_factory.mktemp("viewed")
    port = free_port()
    thread, watched = watch_in_thread(f"ws://127.0.0.1:{port}", WATCHED, 240.0,
                                      {"/tf": 20, "/crane/seat/imu": 200, "/tf_static": 1, "/robot_description": 1})
    proc = cli("run", "--case", CASE, "--out", str(out), "--quiet", "--duration", str(DURATION_S),
               "--view", "--view-port", str(port))
    _stdout, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 0, stderr[-3000:]
    thread.join(timeout=30)
    assert "error" not in watched, watched.get("error")
    return out, watched["value"]


def test_live_view_serves_robot_tf_and_imu(viewed_run):
    _out, (info, channels, got) = viewed_run
    assert info["name"] == "crane_twin" and "time" in info["capabilities"]
    by_topic = {c["topic"]: c for c in channels.values()}
    for topic, type_name in (("/tf", "tf2_msgs/msg/TFMessage"), ("/robot_description", "std_msgs/msg/String"),
                             ("/crane/seat/imu", "sensor_msgs/msg/Imu"),
                             ("/crane/markers", "visualization_msgs/msg/MarkerArray")):
        assert by_topic[topic]["schemaName"] == type_name and by_topic[topic]["encoding"] == "cdr"
        assert by_topic[topic]["schemaEncoding"] == "ros2msg"
    assert "/crane/comfort/running_rms/seat" in by_topic and "/crane/comfort" in by_topic
    # transforms: 19 moving edges per message, stamped in simulation time, the tree's fixed frames
    tf = [decode_tf_message(data) for _log, data in got["/tf"]]
    assert all(len(m) == 19 for m in tf)
    assert {t.child for t in tf[0]} >= {"crane/boom", "crane/seat_body", "crane/grapple"}
    stamps = [m[0].stamp_ns for m in tf]
    assert stamps == sorted(stamps) and all(s % 10_000_000 == 0 for s in stamps)
    static = {t.child for t in decode_tf_message(got["/tf_static"][0][1])}
    assert {"crane/seat", "crane/seat_mount", "crane/backrest", "crane/feet", "crane/log"} <= static
    urdf = decode_string(got["/robot_description"][0][1])
    assert "<robot" in urdf and 'name="psi_c1"' in urdf
    # Imu data, decoded by an independent deserializer
    imu = [TS.deserialize_cdr(data, "sensor_msgs/msg/Imu") for _log, data in got["/crane/seat/imu"]]
    assert {m.header.frame_id for m in imu} == {"crane/seat"}
    assert np.all(np.isfinite([m.linear_acceleration.z for m in imu]))
    logs = [log for log, _ in got["/crane/seat/imu"]]
    assert logs == [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in imu]  # log time = stamp


def test_bag_has_tf_at_joint_rate_and_every_frame_resolves(viewed_run):
    out, _ = viewed_run
    frames, used, counts, qos = set(), {}, {}, {}
    tf_stamps, joint_stamps = [], []
    with AnyReader([out], default_typestore=TS) as reader:
        for c in reader.connections:
            counts[c.topic] = c.msgcount
            qos[c.topic] = c.ext.offered_qos_profiles
        for connection, _t, raw in reader.messages():
            msg = reader.deserialize(raw, connection.msgtype)
            if connection.topic in ("/tf", "/tf_static"):
                for tf in msg.transforms:
                    frames |= {tf.header.frame_id, tf.child_frame_id}
                if connection.topic == "/tf":
                    tf_stamps.append(msg.transforms[0].header.stamp.sec * 10**9 + msg.transforms[0].header.stamp.nanosec)
            headers = [msg.header] if hasattr(msg, "header") else []
            headers += [m.header for m in getattr(msg, "markers", [])]
            for h in headers:
                used.setdefault(h.frame_id, connection.topic)
            if connection.topic == "/crane/joint_states":
                joint_stamps.append(msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec)
    n_joint = int(DURATION_S * 100)
    assert counts["/tf"] == counts["/crane/joint_states"] == n_joint
    assert sorted(tf_stamps) == sorted(joint_stamps)
    assert counts["/tf_static"] == 1 and counts["/robot_description"] == 1
    assert all(p.durability.name == "TRANSIENT_LOCAL" for p in qos["/tf_static"] + qos["/robot_description"])
    unresolved = {f: topic for f, topic in used.items() if f and f not in frames}
    assert not unresolved, f"frame ids not in /tf + /tf_static: {unresolved}"
    assert {"crane/seat", "crane/seat_mount", "crane/backrest", "crane/feet"} <= set(used)
    assert used.get("crane/seat") and "world" in frames


def test_seat_chain_equals_the_simulators_seat_pose(viewed_run, params):
    out, _ = viewed_run
    with open_bag(out) as reader:
        tree = read_transforms(reader)
    assert tree.chain("crane/seat")[-1] == "world"
    reference = simulate(params, CASE, duration_s=DURATION_S)  # = the run's joint states (docs/ros.md)
    arrays = build_arrays(params, CASE)
    Rf, pf = np.zeros((9, 3, 3)), np.zeros((9, 3))
    offset = np.asarray(params["points"]["seat"], float)
    worst = 0.0
    for t_ns, q in zip(reference.joint_time_ns.tolist(), reference.q):
        K.frames(np.ascontiguousarray(q), arrays.lengths, Rf, pf)  # the core's own kinematics: seat body = frame 8
        R, p = tree.pose("crane/seat", t_ns)
        worst = max(worst, np.abs(p - (pf[8] + Rf[8] @ offset)).max(), np.abs(R - Rf[8]).max())
    assert worst < 1e-9, worst


def test_analyze_draws_the_pose(viewed_run, tmp_path):
    out, _ = viewed_run
    from crane_twin.cli import main
    assert main(["analyze", str(out / "run.mcap"), "--out", str(tmp_path / "a")]) == 0
    png = tmp_path / "a" / "pose.png"
    assert png.is_file() and png.stat().st_size > 20_000
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "(pose.png)" in (tmp_path / "a" / "report.md").read_text()


def test_replay_view_serves_the_bag(viewed_run):
    out, _ = viewed_run
    port = free_port()
    thread, watched = watch_in_thread(f"ws://127.0.0.1:{port}", WATCHED, 120.0,
                                      {"/tf": 10, "/crane/seat/imu": 100, "/robot_description": 1})
    proc = cli("replay", str(out), "--view", "--view-port", str(port), "--rate", "0.5")
    _o, stderr = proc.communicate(timeout=180)
    thread.join(timeout=30)
    assert proc.returncode == 0, stderr[-2000:]
    assert "error" not in watched, watched.get("error")
    _info, _channels, got = watched["value"]
    tf = [decode_tf_message(data) for _log, data in got["/tf"]]
    assert tf and all(len(m) == 19 for m in tf)
    assert "<robot" in decode_string(got["/robot_description"][0][1])
    assert len(got["/crane/seat/imu"]) >= 100
    # tf2_msgs has no Python interface here: not published on ROS, said so, served to the viewer all the same
    try:
        import tf2_msgs  # noqa: F401
    except ImportError:
        assert "/tf (tf2_msgs/msg/TFMessage)" in stderr and "served to the viewer" in stderr


def test_taken_view_port_is_a_user_error(tmp_path):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        proc = cli("run", "--out", str(tmp_path / "r"), "--duration", "1", "--view", "--view-port", str(port))
        _o, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 2
    assert f"--view-port {port}" in stderr and "Traceback" not in stderr


def test_marker_template_patches_stamps_and_tips():
    """The simulator's pre-serialized MarkerArray, patched, deserializes as the message it stands for."""
    from rclpy.serialization import deserialize_message
    from visualization_msgs.msg import MarkerArray

    from crane_twin.nodes.visuals import MarkerTemplate
    locations = ("seat_mount", "seat", "backrest", "feet")
    template = MarkerTemplate(locations)
    rng = np.random.default_rng(8)
    for stamp_ns in (0, 1_000_000, 13_999_000_000):
        tips = rng.normal(size=(4, 3))
        msg = deserialize_message(template.fill(stamp_ns, tips.tolist()), MarkerArray)
        assert len(msg.markers) == 8
        for k, loc in enumerate(locations):
            sphere, arrow = msg.markers[2 * k], msg.markers[2 * k + 1]
            assert sphere.header.frame_id == arrow.header.frame_id == f"crane/{loc}"
            assert (arrow.points[0].x, arrow.points[0].y, arrow.points[0].z) == (0.0, 0.0, 0.0)
            assert (arrow.points[1].x, arrow.points[1].y, arrow.points[1].z) == tuple(tips[k])
        for m in msg.markers:
            assert m.header.stamp.sec * 10**9 + m.header.stamp.nanosec == stamp_ns


def _layout_panels(node):
    if isinstance(node, str):
        return [node]
    return _layout_panels(node["first"]) + _layout_panels(node["second"])


def test_foxglove_layout_names_what_the_bag_holds(viewed_run):
    """Every panel of foxglove/crane_twin.json is configured, and every topic and message path it
    plots exists in a recorded bag (the field walked on a message decoded by rosbags)."""
    from pathlib import Path
    layout = json.loads((Path(__file__).resolve().parents[1] / "foxglove" / "crane_twin.json").read_text())
    panels = _layout_panels(layout["layout"])
    assert sorted(panels) == sorted(layout["configById"])
    assert {p.split("!")[0] for p in panels} >= {"3D", "Plot", "DiagnosticSummary", "DiagnosticStatusPanel"}
    three_d = layout["configById"]["3D!crane"]
    assert three_d["layers"]["urdf"]["sourceType"] == "topic"
    topics = {three_d["layers"]["urdf"]["topic"], *three_d["topics"]}
    paths = [s["value"] for cfg in layout["configById"].values() for s in cfg.get("paths", [])]
    topics |= {p.split(".")[0] for p in paths}
    topics |= {cfg["topicToRender"] for cfg in layout["configById"].values() if "topicToRender" in cfg}
    out, _ = viewed_run
    first = {}
    with AnyReader([out], default_typestore=TS) as reader:
        assert topics <= {c.topic for c in reader.connections}, topics - {c.topic for c in reader.connections}
        for connection, _t, raw in reader.messages():
            if connection.topic in topics and connection.topic not in first:
                first[connection.topic] = reader.deserialize(raw, connection.msgtype)
    for path in paths:
        topic, *fields = path.split(".")
        value = first[topic]
        for name in fields:
            value = getattr(value, name)
        assert isinstance(value, float), path
    assert any(p.startswith("/crane/seat/imu.") for p in paths) and any(p.startswith("/crane/seat_mount/imu.") for p in paths)
    assert any(p.startswith("/crane/comfort/running_rms/") for p in paths)


def test_replay_view_derives_tf_for_a_bag_without_it(viewed_run, tmp_path):
    """A bag of ours recorded without /tf (older ones): the viewer gets TF from its joint states and metadata."""
    from crane_twin.bag import BagWriter
    out, _ = viewed_run
    path = tmp_path / "old" / "old.mcap"
    with open_bag(out) as reader, BagWriter(path, reader.crane_twin) as bag:
        topics = {t: ty for t, ty in reader.topics().items() if t not in ("/tf", "/tf_static")}
        for topic, type_name in topics.items():
            bag.add_topic(topic, type_name)
        for topic, _ty, data, log_ns in reader.messages(list(topics)):
            bag.write(topic, data, log_ns)
    port = free_port()
    thread, watched = watch_in_thread(f"ws://127.0.0.1:{port}", WATCHED, 120.0, {"/tf": 10, "/tf_static": 1})
    proc = cli("replay", str(path.parent), "--view", "--view-port", str(port), "--rate", "0.5")
    _o, stderr = proc.communicate(timeout=180)
    thread.join(timeout=30)
    assert proc.returncode == 0, stderr[-2000:]
    _info, _channels, got = watched["value"]
    tf = [decode_tf_message(data) for _log, data in got["/tf"]]
    assert tf and all(len(m) == 19 for m in tf) and all(log == m[0].stamp_ns for (log, _), m in zip(got["/tf"], tf))
    assert "crane/seat" in {t.child for t in decode_tf_message(got["/tf_static"][0][1])}


def test_an_old_client_is_refused_with_a_hint_naming_the_subprotocol(caplog):
    """foxglove-sdk accepts only foxglove.sdk.v1: a client offering foxglove.websocket.v1 (older
    Foxglove, Lichtblick before its sdk.v1 support) gets HTTP 400, and the log says why (issue 18)."""
    from crane_twin.view.server import HANDSHAKE_HINT, FoxgloveView

    view = FoxgloveView(port=0).start()
    url = view.url

    async def connect(protocol):
        try:
            async with websockets.connect(url, subprotocols=[protocol]) as ws:
                return ws.subprotocol
        except websockets.InvalidStatus as error:
            return error.response.status_code

    try:
        with caplog.at_level(logging.INFO, logger="foxglove.websocket.server"):
            assert asyncio.run(connect("foxglove.websocket.v1")) == 400
            deadline = time.monotonic() + 5
            while "handshake failed" not in caplog.text and time.monotonic() < deadline:
                time.sleep(0.05)
            assert asyncio.run(connect(SUBPROTOCOL)) == SUBPROTOCOL
    finally:
        view.close()
    refused = [r.getMessage() for r in caplog.records if "handshake failed" in r.getMessage()]
    assert refused and all(HANDSHAKE_HINT in m for m in refused), caplog.text
    assert "foxglove.sdk.v1" in HANDSHAKE_HINT and "foxglove.websocket.v1" in HANDSHAKE_HINT
