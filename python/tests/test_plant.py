"""The Python plant SDK (``teleop_tap.plant``) against a real run (issue 27).

A plain-Python two-link arm serves as the slave's outside plant of a
virtual-clock run; the run must complete and track the built-in plant's run of
the same scenario. Run from the repository root after ``cargo build --release``:

    python -m unittest discover -s python/tests -v
"""

import csv
import math
import os
import pathlib
import subprocess
import sys
import tempfile
import threading
import unittest

ROOT = pathlib.Path(__file__).resolve().parents[2]
try:
    import teleop_tap  # the installed package (.ci/run installs ./python)
except ImportError:  # run from a checkout without installing
    sys.path.insert(0, str(ROOT / "python"))
    import teleop_tap
from teleop_tap import wire  # noqa: E402
from teleop_tap.plant import Plant, RunEnded, State, TwoLinkArm  # noqa: E402

TELEOP = os.environ.get("TELEOP_BIN", str(ROOT / "target" / "release" / "teleop"))

#: The largest |q_python - q_built-in| over the run (rad) a plain-Python RK4 of
#: the same model may show. Measured: 1.3e-15 rad over the paper's 6 s (both
#: sides, both joints; BENCHMARKS.md): the two differ only in the order of
#: floating-point operations (a 2x2 solve by Cramer's rule against Rust's
#: closed form, t_k = k * dt against k / r), a few ulps that the closed loop
#: does not grow.
TRACKING_BOUND_RAD = 1e-12

SCENARIO = 'name = "pyplant"\nduration_s = 2.0\n'
EXTERNAL = '[slave.plant]\nkind = "external"\nwait_ms = 30000.0\n'


def column(path, name):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return [float(r[name]) for r in rows]


def teleop_run(scenario, out, instance):
    return subprocess.run(
        [TELEOP, "run", str(scenario), "--clock", "virtual", "--instance", instance, "--out", str(out),
         "--quiet", "--no-plots", "--on-fault", "stop"],
        capture_output=True,
        text=True,
        timeout=120,
    )


def serve_slave(instance):
    """The paper's slave arm (its initial state) as the outside plant of
    ``instance``, on a thread; ``got`` receives ``ticks`` or ``error``."""
    got = {}

    def serve():
        try:
            arm = TwoLinkArm(q0=(0.1 * math.pi, 0.12 * math.pi))
            got["ticks"] = arm.run("slave", instance=instance, start_timeout_s=60)
        except Exception as e:  # reported by the tests
            got["error"] = e

    plant = threading.Thread(target=serve)
    plant.start()
    return plant, got


class APythonPlantDrivesARun(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        tmp = pathlib.Path(cls.tmp.name)
        (tmp / "built-in.toml").write_text(SCENARIO)
        (tmp / "python.toml").write_text(SCENARIO + EXTERNAL)
        cls.ref = teleop_run(tmp / "built-in.toml", tmp / "ref", f"pyref{os.getpid()}")
        instance = f"pyplant{os.getpid()}"
        plant, got = serve_slave(instance)
        cls.run_result = teleop_run(tmp / "python.toml", tmp / "py", instance)
        plant.join(timeout=60)
        cls.got = got
        cls.dir = tmp

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def test_the_run_completes_with_the_plant_serving_every_tick(self):
        self.assertEqual(self.ref.returncode, 0, self.ref.stderr)
        self.assertEqual(self.run_result.returncode, 0, self.run_result.stderr)
        self.assertNotIn("error", self.got, self.got)
        self.assertEqual(self.got.get("ticks"), 2000)

    def test_it_tracks_the_built_in_plant(self):
        for side in ("slave", "master"):
            for q in ("q1", "q2"):
                a = column(self.dir / "ref" / f"{side}.csv", q)
                b = column(self.dir / "py" / f"{side}.csv", q)
                self.assertEqual(len(a), len(b))
                worst = max(abs(x - y) for x, y in zip(a, b))
                self.assertLess(worst, TRACKING_BOUND_RAD, f"{side} {q}: max |dq| = {worst:g} rad")


class APythonPlantInRealTime(unittest.TestCase):
    """The same arm driving a real-time run at 100 Hz: the side never waits
    for it (a state not there by its tick is ``plant_late``, counted in
    ``summary.json``); a Python step takes ~0.5 ms of the 10 ms period."""

    def test_a_real_time_run_completes_and_counts_its_late_states(self):
        import json

        with tempfile.TemporaryDirectory() as d:
            tmp = pathlib.Path(d)
            (tmp / "rt.toml").write_text('name = "pyrt"\nduration_s = 3.0\nrate_hz = 100.0\n' + EXTERNAL)
            instance = f"pyplantrt{os.getpid()}"
            plant, got = serve_slave(instance)
            r = subprocess.run(
                [TELEOP, "run", str(tmp / "rt.toml"), "--instance", instance, "--out", str(tmp / "o"),
                 "--quiet", "--no-plots"],
                capture_output=True, text=True, timeout=120,
            )
            plant.join(timeout=60)
            self.assertEqual(r.returncode, 0, r.stderr)
            self.assertNotIn("error", got, got)
            self.assertEqual(got.get("ticks"), 300)
            s = json.loads((tmp / "o" / "summary.json").read_text())
            self.assertEqual(s["plant"], {"master": "built-in", "slave": "external"})
            slave = s["safety"]["slave"]
            late = slave.get("plant_late_ticks", 0)
            self.assertLess(late, 30, f"{late} of 300 ticks acted on a late state")
            self.assertNotIn("non_finite", [e["kind"] for e in slave["events"]])


class ThePlantSaysWhatIsWrong(unittest.TestCase):
    def test_no_run_is_a_timeout_naming_the_instance(self):
        arm = TwoLinkArm(q0=(0.3, 0.4))
        with self.assertRaises(TimeoutError) as e:
            arm.run("slave", instance=f"pynone{os.getpid()}", start_timeout_s=0.3)
        self.assertIn("no run drove the slave's plant", str(e.exception))

    def test_a_role_and_a_node_name_are_checked(self):
        with self.assertRaises(ValueError):
            TwoLinkArm(q0=(0.0, 0.0)).run("operator")
        with self.assertRaises(ValueError):
            TwoLinkArm(q0=(0.0, 0.0)).run("slave", name="teleop.slave")

    def test_another_wire_layout_is_refused_naming_both(self):
        import iceoryx2 as iox2

        instance = f"pyplantlayout{os.getpid()}"
        other = teleop_tap.Tap(instance, name="tap.old-plant")
        attrs = iox2.AttributeSpecifier.new().define(
            iox2.AttributeKey.new(wire.WIRE_LAYOUT_KEY), iox2.AttributeValue.new("0")
        )
        service = (
            other.node.service_builder(iox2.ServiceName.new(f"teleop/{instance}/slave_plant_torque"))
            .publish_subscribe(wire.PlantTorque)
            .subscriber_max_buffer_size(64)
            .max_publishers(1)
            .max_subscribers(9)
            .create_with_attributes(attrs)
        )
        with self.assertRaises(teleop_tap.WireLayoutError) as e:
            TwoLinkArm(q0=(0.0, 0.0)).run("slave", instance=instance, start_timeout_s=1)
        self.assertIn("wire layout 0", str(e.exception))
        self.assertIn(f"speaks layout {wire.WIRE_LAYOUT_VERSION}", str(e.exception))
        del service
        other.close()

    def test_a_state_of_the_wrong_size_is_refused(self):
        class Bad(Plant):
            def initial(self):
                return State((0.0, 0.0, 0.0), (0.0, 0.0))

        with self.assertRaises(ValueError) as e:
            Bad().run("slave", instance=f"pybad{os.getpid()}", start_timeout_s=0.3)
        self.assertIn("q has 3 values", str(e.exception))

    def test_run_ended_carries_the_ticks(self):
        self.assertEqual(RunEnded("x", 7).ticks, 7)


if __name__ == "__main__":
    unittest.main()
