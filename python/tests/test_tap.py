"""The Python tap against docs/WIRE.md and against a real run (issue 13).

Run from the repository root after ``cargo build --release``:

    python -m unittest discover -s python/tests -v

``TELEOP_BIN`` names the teleop binary (default: target/release/teleop).
"""

import csv
import ctypes
import os
import pathlib
import re
import subprocess
import sys
import tempfile
import threading
import time
import unittest

ROOT = pathlib.Path(__file__).resolve().parents[2]
try:
    import teleop_tap  # the installed package (.ci/run installs ./python)
except ImportError:  # run from a checkout without installing
    sys.path.insert(0, str(ROOT / "python"))
    import teleop_tap
from teleop_tap import wire  # noqa: E402

# Where the imported package lives, for the `python -m teleop_tap` test.
PACKAGE_PARENT = str(pathlib.Path(teleop_tap.__file__).resolve().parents[1])

TELEOP = os.environ.get("TELEOP_BIN", str(ROOT / "target" / "release" / "teleop"))


def wire_md_layouts():
    """docs/WIRE.md's payload sections: name -> (size, align, [(field, type, offset)])."""
    out, current = {}, None
    for line in (ROOT / "docs" / "WIRE.md").read_text().splitlines():
        m = re.match(r"### `([^`]+)` — size (\d+), align (\d+)", line)
        if m:
            current = m.group(1)
            out[current] = (int(m.group(2)), int(m.group(3)), [])
        elif line.startswith("## "):
            current = None
        elif current and line.startswith("| `"):
            cells = [c.strip().strip("`") for c in line.strip().strip("|").split("|")]
            out[current][2].append((cells[0], cells[1], int(cells[2])))
    return out


class WireLayout(unittest.TestCase):
    def test_structures_match_wire_md(self):
        doc = wire_md_layouts()
        self.assertEqual(sorted(doc), sorted(wire.PAYLOADS), "payloads documented vs defined")
        for name, (size, align, fields) in doc.items():
            t = wire.PAYLOADS[name]
            self.assertEqual(ctypes.sizeof(t), size, name)
            self.assertEqual(ctypes.alignment(t), align, name)
            mine = [(f, wire.rust_type(ct), getattr(t, f).offset) for f, ct in t._fields_]
            self.assertEqual(mine, fields, name)

    def test_layout_version_matches_wire_md(self):
        text = (ROOT / "docs" / "WIRE.md").read_text()
        self.assertIn(f"**Wire layout version: {wire.WIRE_LAYOUT_VERSION}.**", text)
        self.assertIn(f'`{wire.WIRE_LAYOUT_KEY} = "{wire.WIRE_LAYOUT_VERSION}"`', text)

    def test_a_tap_may_not_pose_as_teleop(self):
        with self.assertRaises(ValueError):
            teleop_tap.Tap("x", name="teleop.master")

    def test_another_wire_layout_is_refused_naming_both(self):
        import iceoryx2 as iox2

        instance = f"pylayout{os.getpid()}"
        other = teleop_tap.Tap(instance, name="tap.old-writer")
        attrs = iox2.AttributeSpecifier.new().define(
            iox2.AttributeKey.new(wire.WIRE_LAYOUT_KEY), iox2.AttributeValue.new("0")
        )
        service = (
            other.node.service_builder(iox2.ServiceName.new(f"teleop/{instance}/master_to_channel"))
            .publish_subscribe(wire.WireSample)
            .create_with_attributes(attrs)
        )
        with teleop_tap.Tap(instance) as tap:
            with self.assertRaises(teleop_tap.WireLayoutError) as e:
                tap.attach()
            self.assertIn("wire layout 0", str(e.exception))
            self.assertIn(f"speaks layout {wire.WIRE_LAYOUT_VERSION}", str(e.exception))
        del service
        other.close()


def read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header = rows[0]
    return header, rows[1:]


class TapARealRun(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        tmp = pathlib.Path(cls.tmp.name)
        scenario = tmp / "short.toml"
        scenario.write_text('name = "py"\nduration_s = 2.0\n')
        cls.out = tmp / "run"
        cls.instance = f"py{os.getpid()}"
        # The tap comes first and waits for the run.
        cls.tap = teleop_tap.Tap(cls.instance)
        got = {}

        def read():
            cls.tap.wait_attached(timeout_s=60)
            got["samples"] = list(cls.tap.samples(timeout_s=60))

        reader = threading.Thread(target=read)
        reader.start()
        time.sleep(0.2)
        cls.result = subprocess.run(
            [TELEOP, "run", str(scenario), "--instance", cls.instance, "--out", str(cls.out), "--no-plots", "--mcap"],
            capture_output=True,
            text=True,
            timeout=120,
        )
        reader.join(timeout=60)
        cls.samples = got.get("samples", [])

    @classmethod
    def tearDownClass(cls):
        cls.tap.close()
        cls.tmp.cleanup()

    def test_the_run_completed_and_listed_the_tap(self):
        self.assertEqual(self.result.returncode, 0, self.result.stderr)
        self.assertIn("tap attached", self.result.stderr)
        self.assertIn("tap.python", self.result.stderr)
        self.assertTrue(self.tap.run_ended)

    def test_samples_match_the_csvs(self):
        for stream, side in (("master_to_channel", "master"), ("slave_to_channel", "slave")):
            header, rows = read_csv(self.out / f"{side}.csv")
            col = {h: i for i, h in enumerate(header)}
            by_tick = {round(float(r[col["t_s"]]) * 1000): r for r in rows}
            mine = [s for s in self.samples if s.stream == stream]
            published = [r for r in rows if r[col["held"]] == "0"]
            self.assertEqual(len(mine), len(published), f"{side}: a sample a published tick")
            for s in mine:
                row = by_tick[s.seq]
                self.assertEqual(s.q, (float(row[col["q1"]]), float(row[col["q2"]])), f"{side} tick {s.seq}")
                self.assertEqual(s.tau, (float(row[col["tau1"]]), float(row[col["tau2"]])), f"{side} tick {s.seq}")
                self.assertEqual(s.state, row[col["state"]] if row[col["state"]] != "resuming" else "tracking")
                self.assertAlmostEqual(s.t_s, s.seq / 1000.0, places=9)

    def test_released_samples_carry_the_delay(self):
        released = [s for s in self.samples if s.stream == "channel_to_slave"]
        self.assertGreater(len(released), 1000)
        for s in released:
            self.assertGreater(s.delay_ms, 599.0)
            self.assertLess(s.delay_ms, 700.0)

    def test_numpy_rows(self):
        rows = teleop_tap.to_numpy([s for s in self.samples if s.stream == "master_to_channel"])
        self.assertEqual(rows["q"].shape[1], 2)
        first = [s for s in self.samples if s.stream == "master_to_channel"][0]
        self.assertEqual(int(rows["seq"][0]), first.seq)
        self.assertEqual(tuple(rows["q"][0]), first.q)
        self.assertEqual(rows["stream"][0], "master_to_channel")
        self.assertEqual(rows["state"][0], first.state)
        if first.t_s is not None:
            self.assertAlmostEqual(float(rows["t_s"][0]), first.t_s)
        self.assertTrue(all(d != d for d in rows["delay_ms"]), "samples on the way in have no delay")
        released = [s for s in self.samples if s.stream == "channel_to_slave"]
        rrows = teleop_tap.to_numpy(released)
        self.assertAlmostEqual(float(rrows["delay_ms"][0]), released[0].delay_ms)

    def test_mcap_reads_back_with_the_python_reader(self):
        # Protobuf in Foxglove's schemas (issue 28), decoded with the
        # embedded schemas by mcap-protobuf-support.
        from mcap.reader import make_reader
        from mcap_protobuf.decoder import DecoderFactory

        counts, first = {}, {}
        with open(self.out / "recording.mcap", "rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            for schema, channel, message, decoded in reader.iter_decoded_messages():
                counts[channel.topic] = counts.get(channel.topic, 0) + 1
                first.setdefault(channel.topic, (schema.name, decoded))
        header, rows = read_csv(self.out / "master.csv")
        self.assertEqual(counts["/master/arm"], len(rows))
        self.assertEqual(first["/master/arm"][0], "armstate.ArmState")
        self.assertEqual(first["/master/arm"][1].q[0], float(rows[0][header.index("q1")]))
        self.assertIn("/m2s/delay", counts)
        self.assertEqual(first["/events"][0], "foxglove.Log")


class ATapThatFallsBehind(unittest.TestCase):
    def test_it_is_warned_and_counts_what_it_missed(self):
        # A virtual-time run goes as fast as the machine: a tap reading every
        # 1.5 s overflows its 1024-sample queues and must say so.
        import warnings

        with tempfile.TemporaryDirectory() as d:
            d = pathlib.Path(d)
            scenario = d / "s.toml"
            scenario.write_text('name = "behind"\nduration_s = 6.0\n')
            instance = f"pyslow{os.getpid()}"
            tap = teleop_tap.Tap(instance)
            run = subprocess.Popen(
                [TELEOP, "run", str(scenario), "--clock", "virtual", "--instance", instance, "--out", str(d / "r"),
                 "--no-plots"],
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
            try:
                tap.wait_attached(timeout_s=60)
                with warnings.catch_warnings(record=True) as caught:
                    warnings.simplefilter("always")
                    deadline = time.monotonic() + 60
                    while not tap.run_ended and time.monotonic() < deadline:
                        tap.poll()
                        time.sleep(1.5)
                    tap.poll()
                self.assertEqual(run.wait(timeout=60), 0)
                overflow = [w for w in caught if issubclass(w.category, teleop_tap.TapOverflowWarning)]
                self.assertTrue(overflow, "no TapOverflowWarning from a tap that fell behind")
                self.assertGreater(sum(tap.missed.values()), 0, tap.missed)
            finally:
                run.kill()
                tap.close()


class CommandLine(unittest.TestCase):
    def test_module_prints_a_run(self):
        instance = f"pycli{os.getpid()}"
        with tempfile.TemporaryDirectory() as tmp:
            scenario = pathlib.Path(tmp) / "s.toml"
            scenario.write_text('name = "cli"\nduration_s = 1.0\n')
            env = dict(os.environ, PYTHONPATH=PACKAGE_PARENT)
            tap = subprocess.Popen(
                [sys.executable, "-m", "teleop_tap", "--instance", instance, "--stream", "channel_to_master", "--csv"],
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
                env=env,
            )
            time.sleep(1.0)
            run = subprocess.run(
                [TELEOP, "run", str(scenario), "--instance", instance, "--out", str(pathlib.Path(tmp) / "r"), "--no-plots"],
                capture_output=True,
                text=True,
                timeout=120,
            )
            out, err = tap.communicate(timeout=60)
            self.assertEqual(run.returncode, 0, run.stderr)
            self.assertEqual(tap.returncode, 0, err)
            lines = out.splitlines()
            self.assertEqual(lines[0], "stream,seq,t_s,state,q1,q2,qd1,qd2,tau1,tau2,delay_ms")
            self.assertGreater(len(lines), 300)
            self.assertTrue(all(line.startswith("channel_to_master,") for line in lines[1:]))
            self.assertIn("the run ended", err)


if __name__ == "__main__":
    unittest.main()
