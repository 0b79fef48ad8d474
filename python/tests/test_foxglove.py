"""`teleop foxglove` against a Foxglove client on loopback (issue 28).

The client speaks Foxglove's WebSocket protocol with the `websockets` package:
it asks for the protocol's subprotocol, reads the advertised channels,
subscribes to every one and decodes each message with the schema the server
advertised (protobuf, through `google.protobuf`). Checked: joint states with
the run's own values (its CSV, tick by tick), transforms whose chain puts the
tool where the arm's kinematics say, the achieved delay, a viewer that
attaches in the middle of a run and follows the instance to its next run, and
a client that never reads leaving the run's results unchanged.

Run from the repository root after ``cargo build --release``:

    python -m unittest discover -s python/tests -v
"""

import asyncio
import base64
import csv
import hashlib
import json
import math
import os
import pathlib
import struct
import subprocess
import tempfile
import threading
import time
import unittest

ROOT = pathlib.Path(__file__).resolve().parents[2]
TELEOP = os.environ.get("TELEOP_BIN", str(ROOT / "target" / "release" / "teleop"))
SUBPROTOCOL = "foxglove.sdk.v1"
LIVE_TOPICS = {"/master/arm", "/slave/arm", "/m2s/delay", "/s2m/delay", "/tf", "/events"}


def message_class(name, schema_b64):
    """The protobuf class of `name` from an advertised FileDescriptorSet."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    fds = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(schema_b64))
    pool = descriptor_pool.DescriptorPool()
    pending = list(fds.file)
    added = set()
    while pending:
        ready = [f for f in pending if all(d in added for d in f.dependency)]
        if not ready:
            raise ValueError(f"{name}: unresolved imports in {[f.name for f in pending]}")
        for f in ready:
            pool.Add(f)
            added.add(f.name)
            pending.remove(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(name))


class Client:
    """A Foxglove client in a thread: subscribes to every advertised channel
    and keeps `(topic, log_time, decoded)`; with `read=False` it subscribes and
    then never reads again."""

    def __init__(self, port, read=True):
        self.port, self.read = port, read
        self.channels, self.messages = {}, []
        self.subscribed = threading.Event()
        self.done = threading.Event()
        self.error = None
        self.thread = threading.Thread(target=lambda: asyncio.run(self._main()), daemon=True)
        self.thread.start()

    async def _main(self):
        import websockets

        try:
            async with websockets.connect(
                f"ws://127.0.0.1:{self.port}", subprotocols=[SUBPROTOCOL], max_size=None, max_queue=1
            ) as ws:
                assert ws.subprotocol == SUBPROTOCOL, ws.subprotocol
                subs, classes, next_id = {}, {}, 1
                while not self.done.is_set():
                    if not self.read and self.subscribed.is_set():
                        await asyncio.sleep(0.05)
                        continue
                    try:
                        m = await asyncio.wait_for(ws.recv(), timeout=0.2)
                    except asyncio.TimeoutError:
                        continue
                    if isinstance(m, str):
                        op = json.loads(m)
                        if op["op"] == "advertise":
                            new = []
                            for c in op["channels"]:
                                self.channels[c["topic"]] = c
                                subs[next_id] = c["topic"]
                                classes[c["topic"]] = message_class(c["schemaName"], c["schema"])
                                new.append({"id": next_id, "channelId": c["id"]})
                                next_id += 1
                            await ws.send(json.dumps({"op": "subscribe", "subscriptions": new}))
                            if LIVE_TOPICS <= set(self.channels):
                                self.subscribed.set()
                    elif m[0] == 1:  # messageData: opcode, subscription id, log time, payload
                        sid, log_time = struct.unpack_from("<IQ", m, 1)
                        topic = subs[sid]
                        self.messages.append((topic, log_time, classes[topic].FromString(m[13:])))
        except Exception as e:  # noqa: BLE001 - reported by the test
            self.error = e
            self.subscribed.set()

    def close(self):
        self.done.set()
        self.thread.join(timeout=10)

    def of(self, topic):
        return [(t, m) for top, t, m in self.messages if top == topic]


class Viewer:
    """`teleop foxglove --port 0` on an instance; `port` from its first line."""

    def __init__(self, instance):
        self.proc = subprocess.Popen(
            [TELEOP, "foxglove", "--instance", instance, "--port", "0"],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        line = self.proc.stdout.readline()
        self.port = int(line.split("ws://127.0.0.1:")[1].split(" ")[0])

    def stop(self):
        self.proc.terminate()
        out, err = self.proc.communicate(timeout=20)
        return self.proc.returncode, err


def start_run(scenario, instance, out, *extra):
    return subprocess.Popen(
        [TELEOP, "run", str(scenario), "--instance", instance, "--out", str(out), "--no-plots", *extra],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )


def read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


def compose(transforms):
    """The last child's origin in the first parent's frame."""
    p = [0.0, 0.0, 0.0]
    for f in reversed(transforms):
        u, w = (f.rotation.x, f.rotation.y, f.rotation.z), f.rotation.w

        def cross(a, b):
            return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]

        t1 = cross(u, p)
        t2 = cross(u, t1)
        r = [p[i] + 2 * w * t1[i] + 2 * t2[i] for i in range(3)]
        p = [f.translation.x + r[0], f.translation.y + r[1], f.translation.z + r[2]]
    return p


class ALiveView(unittest.TestCase):
    """One viewer that attaches to run A in its middle, then follows the
    instance to run B; one client reading everything."""

    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        d = pathlib.Path(cls.tmp.name)
        cls.instance = f"pyfox{os.getpid()}"
        (d / "a.toml").write_text('name = "paper"\nduration_s = 3.0\n')
        (d / "b.toml").write_text('name = "paper"\nduration_s = 2.0\n')
        cls.out_a, cls.out_b = d / "a", d / "b"
        run_a = start_run(d / "a.toml", cls.instance, cls.out_a)
        time.sleep(2.0)  # the launcher's start, then about a second of run A
        cls.viewer = Viewer(cls.instance)
        cls.client = Client(cls.viewer.port)
        cls.client.subscribed.wait(timeout=30)
        _, err = run_a.communicate(timeout=120)
        assert run_a.returncode == 0, err
        time.sleep(0.5)
        cls.between = len(cls.client.messages)
        run_b = start_run(d / "b.toml", cls.instance, cls.out_b)
        _, err = run_b.communicate(timeout=120)
        assert run_b.returncode == 0, err
        time.sleep(1.0)
        cls.client.close()
        cls.code, cls.viewer_err = cls.viewer.stop()
        cls.wall = time.time()

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def test_the_channels_are_advertised_with_protobuf_schemas(self):
        self.assertIsNone(self.client.error)
        self.assertLessEqual(LIVE_TOPICS, set(self.client.channels))
        for topic in LIVE_TOPICS:
            c = self.client.channels[topic]
            self.assertEqual(c["encoding"], "protobuf", topic)
            self.assertEqual(c["schemaEncoding"], "protobuf", topic)
        self.assertEqual(self.client.channels["/tf"]["schemaName"], "foxglove.FrameTransforms")
        self.assertEqual(self.client.channels["/master/arm"]["schemaName"], "armstate.ArmState")
        self.assertEqual(self.viewer_code(), 0)

    def viewer_code(self):
        return self.code

    def runs(self, topic):
        """The messages of `topic` split at the gap between the two runs."""
        msgs = [(t, m) for i, (top, t, m) in enumerate(self.client.messages) if top == topic]
        split = sum(1 for top, _, _ in self.client.messages[: self.between] if top == topic)
        return msgs[:split], msgs[split:]

    def check_against_csv(self, msgs, out, side):
        header, rows = read_csv(out / f"{side}.csv")
        q1, q2, tau1 = header.index("q1"), header.index("q2"), header.index("tau1")
        self.assertGreater(len(msgs), 100, side)
        for _, m in msgs[::53]:
            row = rows[m.tick]
            self.assertEqual(m.q[0], float(row[q1]), f"{side} tick {m.tick}")
            self.assertEqual(m.q[1], float(row[q2]), f"{side} tick {m.tick}")
            self.assertEqual(m.tau[0], float(row[tau1]), f"{side} tick {m.tick}")
            self.assertEqual(m.state, "tracking")

    def test_joint_states_are_the_runs_own_values_in_both_runs(self):
        for side in ("master", "slave"):
            a, b = self.runs(f"/{side}/arm")
            # Run A was joined in its middle, run B from its start.
            self.assertGreater(a[0][1].tick, 200, f"{side}: joined run A in its middle")
            self.assertLess(b[0][1].tick, 50, f"{side}: run B from its start")
            self.assertEqual(b[-1][1].tick, 1999, f"{side}: run B to its end")
            self.check_against_csv(a, self.out_a, side)
            self.check_against_csv(b, self.out_b, side)
            # Log times are wall-clock, in the last minutes.
            self.assertLess(abs(b[-1][0] / 1e9 - self.wall), 120)

    def test_transforms_put_the_tool_where_the_kinematics_say(self):
        q_at = {}
        for t, m in self.client.of("/master/arm"):
            q_at[t] = (m.q[0], m.q[1])
        chains = [
            (t, m) for t, m in self.client.of("/tf") if m.transforms[0].child_frame_id == "master/base"
        ]
        self.assertGreater(len(chains), 1000)
        checked = 0
        for t, m in chains[::41]:
            names = [(f.parent_frame_id, f.child_frame_id) for f in m.transforms]
            self.assertEqual(
                names,
                [("world", "master/base"), ("master/base", "master/link1"), ("master/link1", "master/link2"),
                 ("master/link2", "master/tool")],
            )
            q = q_at.get(t)
            if q is None:
                continue
            p = compose(m.transforms)
            want = [math.cos(q[0]) + 0.8 * math.cos(q[0] + q[1]), -1.0,
                    math.sin(q[0]) + 0.8 * math.sin(q[0] + q[1])]
            for i in range(3):
                self.assertAlmostEqual(p[i], want[i], places=9)
            checked += 1
        self.assertGreater(checked, 20)
        remote = [m for _, m in self.client.of("/tf") if m.transforms[0].child_frame_id == "slave/remote/base"]
        self.assertTrue(remote, "the master as the slave has it")

    def test_the_achieved_delay_is_the_profiles(self):
        for topic in ("/m2s/delay", "/s2m/delay"):
            _, b = self.runs(topic)
            self.assertGreater(len(b), 1000, topic)
            delays = sorted(m.delay_ms for _, m in b)
            median = delays[len(delays) // 2]
            self.assertGreater(median, 599.0, topic)
            self.assertLess(median, 610.0, topic)
            self.assertTrue(all(m.fate == "released" for _, m in b))

    def test_the_recording_has_the_same_topics_and_its_transforms_chain_base_to_tool(self):
        from mcap.reader import make_reader
        from mcap_protobuf.decoder import DecoderFactory

        mcap_file = self.out_b / "again.mcap"
        subprocess.run([TELEOP, "export", str(self.out_b), "--mcap", str(mcap_file)], check=True,
                       stdout=subprocess.DEVNULL)
        by_topic = {}
        with open(mcap_file, "rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            for schema, channel, message, decoded in reader.iter_decoded_messages():
                by_topic.setdefault(channel.topic, []).append((message.log_time, decoded))
        self.assertLessEqual(LIVE_TOPICS, set(by_topic))
        header, rows = read_csv(self.out_b / "slave.csv")
        self.assertEqual(len(by_topic["/slave/arm"]), len(rows))
        summary = json.loads((self.out_b / "summary.json").read_text())
        start = summary["started_unix_ns"]
        self.assertEqual(by_topic["/slave/arm"][0][0], start, "tick 0's wall-clock instant")
        self.assertLess(abs(start / 1e9 - self.wall), 120, "not 1970")
        q1, q2 = header.index("q1"), header.index("q2")
        chains = [(t, m) for t, m in by_topic["/tf"] if m.transforms[0].child_frame_id == "slave/base"]
        self.assertEqual(len(chains), len(rows))
        for (t, m), row in list(zip(chains, rows))[::97]:
            self.assertEqual([f.child_frame_id for f in m.transforms],
                             ["slave/base", "slave/link1", "slave/link2", "slave/tool"])
            a, b = float(row[q1]), float(row[q2])
            p = compose(m.transforms)
            want = [math.cos(a) + 0.8 * math.cos(a + b), 1.0, math.sin(a) + 0.8 * math.sin(a + b)]
            for i in range(3):
                self.assertAlmostEqual(p[i], want[i], places=9)

    def test_the_shipped_layout_plots_fields_the_view_has(self):
        # docs/foxglove/teleop.json: every message path of its panels names
        # an advertised topic and a field of that topic's schema.
        layout = json.loads((ROOT / "docs" / "foxglove" / "teleop.json").read_text())
        panels = layout["configById"]
        self.assertIn("3D!teleop-arms", panels)

        def ids(node):
            if isinstance(node, str):
                return [node]
            return ids(node["first"]) + ids(node["second"])

        self.assertEqual(sorted(ids(layout["layout"])), sorted(panels), "every panel is placed")
        paths = [p["value"] for cfg in panels.values() for p in cfg.get("paths", [])]
        paths += [cfg["topicToRender"] for cfg in panels.values() if "topicToRender" in cfg]
        self.assertGreater(len(paths), 10)
        decoded = {top: m for top, _, m in self.client.messages}
        for path in paths:
            topic, _, field = path.partition(".")
            self.assertIn(topic, self.client.channels, path)
            if field:
                name = field.split("[")[0]
                self.assertIn(name, [f.name for f in decoded[topic].DESCRIPTOR.fields], path)

    def test_events_say_the_start_the_profiles_and_the_end(self):
        texts = [m.message for _, m in self.client.of("/events")]
        self.assertTrue(any(t.startswith("start: tick 0") for t in texts), texts)
        self.assertTrue(any(t.startswith("profile: constant (m2s") for t in texts), texts)
        self.assertTrue(any(t.startswith("done") for t in texts), texts)


def digest(path):
    return hashlib.sha256(pathlib.Path(path).read_bytes()).hexdigest()


class AClientThatNeverReads(unittest.TestCase):
    def test_does_not_change_the_run(self):
        # A run in virtual time is the same bit for bit run after run: one
        # beside a viewer whose client subscribed to everything and stopped
        # reading has the same CSVs and the same channel counters as one
        # without.
        with tempfile.TemporaryDirectory() as d:
            d = pathlib.Path(d)
            scenario = d / "s.toml"
            scenario.write_text('name = "paper"\nduration_s = 3.0\n')
            base = f"pyfoxb{os.getpid()}"
            r = start_run(scenario, base, d / "alone", "--clock", "virtual")
            _, err = r.communicate(timeout=120)
            self.assertEqual(r.returncode, 0, err)

            instance = f"pyfoxn{os.getpid()}"
            viewer = Viewer(instance)
            stuck = Client(viewer.port, read=False)
            self.assertTrue(stuck.subscribed.wait(timeout=30))
            r = start_run(scenario, instance, d / "beside", "--clock", "virtual")
            _, err = r.communicate(timeout=120)
            self.assertEqual(r.returncode, 0, err)
            # The viewer still serves: a client that reads gets the next run.
            reader = Client(viewer.port)
            self.assertTrue(reader.subscribed.wait(timeout=30))
            r = start_run(scenario, instance, d / "next", "--clock", "virtual")
            _, err = r.communicate(timeout=120)
            self.assertEqual(r.returncode, 0, err)
            time.sleep(1.0)
            reader.close()
            stuck.close()
            code, verr = viewer.stop()
            self.assertEqual(code, 0, verr)
            self.assertIsNone(stuck.error)
            self.assertGreater(len(reader.of("/master/arm")), 100)

            for f in ("master.csv", "slave.csv"):
                self.assertEqual(digest(d / "alone" / f), digest(d / "beside" / f), f)
            alone = json.loads((d / "alone" / "summary.json").read_text())
            beside = json.loads((d / "beside" / "summary.json").read_text())
            self.assertEqual(alone["channel"], beside["channel"])
            self.assertEqual(alone["safety"], beside["safety"])
            self.assertEqual(alone["outcome"], beside["outcome"])


if __name__ == "__main__":
    unittest.main()
