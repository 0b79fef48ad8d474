"""MuJoCo as the slave's outside plant (issue 27): the paper's experiment
with ``scenarios/paper-mujoco.toml`` completes and tracks the built-in
plant within the bounds BENCHMARKS.md documents.

Run from the repository root after ``cargo build --release``, with the
package's ``mujoco`` extra installed (``.ci/run`` does both).
"""

import csv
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
from teleop_tap.mujoco_plant import MujocoArm, slave_of  # noqa: E402

TELEOP = os.environ.get("TELEOP_BIN", str(ROOT / "target" / "release" / "teleop"))
SCENARIO = ROOT / "scenarios" / "paper-mujoco.toml"

#: Open loop (the built-in run's slave torques, tick by tick, into MuJoCo):
#: max |dq| over the paper's 6 s, measured 1.76e-3 rad with MuJoCo 3.17.0.
#: Coulomb friction's sign(q') held over each MuJoCo step against Teleop's
#: per-RK4-stage evaluation is nearly all of it: without Coulomb friction the
#: gap is 4.0e-5 rad (BENCHMARKS.md).
OPEN_LOOP_BOUND_RAD = 4e-3
#: Closed loop (MuJoCo driving the run, both sides' q against the built-in
#: run's): measured 1.6e-2 rad (the controller reacts to the plant's
#: difference, and the master to the slave's).
CLOSED_LOOP_BOUND_RAD = 4e-2


def column(path, name):
    with open(path, newline="") as f:
        return [float(r[name]) for r in csv.DictReader(f)]


def teleop_run(args, out, instance):
    return subprocess.run(
        [TELEOP, "run", *args, "--clock", "virtual", "--instance", instance, "--out", str(out), "--quiet",
         "--no-plots", "--on-fault", "stop"],
        capture_output=True,
        text=True,
        timeout=300,
    )


class MujocoDrivesThePapersSlave(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        cls.dir = pathlib.Path(cls.tmp.name)
        cls.ref = teleop_run([], cls.dir / "ref", f"mjref{os.getpid()}")
        instance = f"mj{os.getpid()}"
        env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT / "python"), os.environ.get("PYTHONPATH", "")]))
        cls.plant = subprocess.Popen(
            [sys.executable, "-m", "teleop_tap.mujoco_plant", str(SCENARIO), "--instance", instance],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
        )
        cls.run_result = teleop_run([str(SCENARIO)], cls.dir / "mj", instance)
        try:
            cls.plant_out, cls.plant_err = cls.plant.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            cls.plant.kill()
            cls.plant_out, cls.plant_err = cls.plant.communicate()

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def test_the_run_completes_with_mujoco_serving_every_tick(self):
        self.assertEqual(self.ref.returncode, 0, self.ref.stderr)
        self.assertEqual(self.run_result.returncode, 0, self.run_result.stderr)
        self.assertEqual(self.plant.returncode, 0, self.plant_err)
        self.assertIn("served 6000 ticks", self.plant_err)
        self.assertIn("outcome completed", self.run_result.stdout)

    def test_with_the_same_torques_it_tracks_the_built_in_plant(self):
        slave = self.dir / "ref" / "slave.csv"
        tau = list(zip(column(slave, "tau1"), column(slave, "tau2")))
        q = list(zip(column(slave, "q1"), column(slave, "q2")))
        arm = MujocoArm(slave_of(SCENARIO))
        worst = 0.0
        for k in range(len(tau) - 1):
            s = arm.step(tau[k], 0.001)
            worst = max(worst, abs(s.q[0] - q[k + 1][0]), abs(s.q[1] - q[k + 1][1]))
        self.assertGreater(worst, 0.0, "MuJoCo is another integrator: the tracks must differ somewhat")
        self.assertLess(worst, OPEN_LOOP_BOUND_RAD, f"open loop: max |dq| = {worst:g} rad over 6 s")

    def test_in_the_loop_it_tracks_the_built_in_run(self):
        for side in ("master", "slave"):
            for n in ("q1", "q2"):
                a = column(self.dir / "ref" / f"{side}.csv", n)
                b = column(self.dir / "mj" / f"{side}.csv", n)
                self.assertEqual(len(a), len(b))
                worst = max(abs(x - y) for x, y in zip(a, b))
                self.assertLess(worst, CLOSED_LOOP_BOUND_RAD, f"{side} {n}: max |dq| = {worst:g} rad")

    def test_a_scenario_it_cannot_model_is_refused_naming_the_field(self):
        for text, field in [
            ('[slave.plant]\nkind = "external"\n[slave.environment]\nkind = "wall"\njoint = 2\nposition_rad = 0.5\n'
             "stiffness_nm_per_rad = 100.0\n", "slave.environment.kind"),
            ('name = "x"\n', "slave.plant.kind"),
        ]:
            path = self.dir / "bad.toml"
            path.write_text(text)
            with self.assertRaises(ValueError) as e:
                slave_of(path)
            self.assertIn(field, str(e.exception))
            self.assertIn("allowed:", str(e.exception))


if __name__ == "__main__":
    unittest.main()
