"""The master-side device (``teleop_tap.device``, issue 27): replaying a run's
recorded master motion as the master's outside plant reproduces that run,
both sides bit for bit, in virtual time; a recording is replayed in time.
"""

import os
import pathlib
import subprocess
import sys
import tempfile
import unittest

ROOT = pathlib.Path(__file__).resolve().parents[2]
try:
    import teleop_tap  # noqa: F401  (the installed package)
except ImportError:
    sys.path.insert(0, str(ROOT / "python"))
from teleop_tap.device import ReplayDevice, read_recording  # noqa: E402

TELEOP = os.environ.get("TELEOP_BIN", str(ROOT / "target" / "release" / "teleop"))
SCENARIO = 'name = "device"\nduration_s = 2.0\n'


def teleop_run(scenario, out, instance):
    return subprocess.run(
        [TELEOP, "run", str(scenario), "--clock", "virtual", "--instance", instance, "--out", str(out), "--quiet",
         "--no-plots", "--on-fault", "stop"],
        capture_output=True,
        text=True,
        timeout=120,
    )


class ReplayingTheOperatorsMotion(unittest.TestCase):
    def test_the_replayed_master_reproduces_the_run(self):
        with tempfile.TemporaryDirectory() as d:
            d = pathlib.Path(d)
            (d / "ref.toml").write_text(SCENARIO)
            (d / "dev.toml").write_text(SCENARIO + '[master.plant]\nkind = "external"\nwait_ms = 30000.0\n')
            ref = teleop_run(d / "ref.toml", d / "ref", f"devref{os.getpid()}")
            self.assertEqual(ref.returncode, 0, ref.stderr)
            instance = f"dev{os.getpid()}"
            env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT / "python"), os.environ.get("PYTHONPATH", "")]))
            device = subprocess.Popen(
                [sys.executable, "-m", "teleop_tap.device", str(d / "ref" / "master.csv"), "--instance", instance],
                stderr=subprocess.PIPE,
                text=True,
                env=env,
            )
            run = teleop_run(d / "dev.toml", d / "dev", instance)
            _, err = device.communicate(timeout=60)
            self.assertEqual(run.returncode, 0, run.stderr)
            self.assertEqual(device.returncode, 0, err)
            self.assertIn("served 2000 ticks", err)
            for csv_name in ("master.csv", "slave.csv"):
                self.assertEqual(
                    (d / "dev" / csv_name).read_bytes(),
                    (d / "ref" / csv_name).read_bytes(),
                    f"{csv_name}: the replayed run differs from the recorded one",
                )

    def test_a_recording_is_replayed_in_time_not_row_by_row(self):
        with tempfile.TemporaryDirectory() as d:
            path = pathlib.Path(d) / "rec.csv"
            # 100 Hz: a row every 10 ms; the run ticks at 1 kHz.
            path.write_text("t_s,q1,q2,qd1,qd2\n0.0,0.0,1.0,0,0\n0.01,1.0,1.0,0,0\n0.02,3.0,1.0,0,0\n")
            dev = ReplayDevice(*read_recording(path))
            self.assertEqual(dev.initial().q, (0.0, 1.0))
            q = [dev.step((0.0, 0.0), 0.001).q[0] for _ in range(25)]
            self.assertAlmostEqual(q[4], 0.5)  # t = 5 ms: halfway between the first two rows
            self.assertAlmostEqual(q[14], 2.0)  # t = 15 ms
            self.assertEqual(q[24], 3.0)  # past the last row: held

    def test_a_bad_recording_names_the_line_and_what_is_allowed(self):
        with tempfile.TemporaryDirectory() as d:
            path = pathlib.Path(d) / "rec.csv"
            path.write_text("t_s,q1,q2,qd1,qd2\n0.0,0,0,0,0\n0.0,1,1,0,0\n")
            with self.assertRaises(ValueError) as e:
                read_recording(path)
            self.assertIn("rec.csv:3", str(e.exception))
            self.assertIn("allowed: times that increase", str(e.exception))
            path.write_text("t_s,q1\n0.0,0\n")
            with self.assertRaises(ValueError) as e:
                read_recording(path)
            self.assertIn("no column q2, qd1, qd2", str(e.exception))


if __name__ == "__main__":
    unittest.main()
