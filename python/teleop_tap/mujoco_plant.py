"""MuJoCo as the slave's outside plant (issue 27).

    python -m teleop_tap.mujoco_plant scenarios/paper-mujoco.toml --instance lab &
    teleop run scenarios/paper-mujoco.toml --clock virtual --instance lab

The scenario's slave arm as an MJCF model (``mjcf``): two massless links with
point masses at their tips, hinges about the horizontal axis so that ``q`` is
measured from the horizontal and gravity pulls it down (MODEL §1, paper
eq. 39-41), gravity ``g0`` from the scenario. MuJoCo integrates the rigid body
(its RK4, ``substeps`` steps a tick); friction ``F q' + fc sign(q')`` and the
disturbance ``tau_d = gain sin(t) q q'`` are applied as MODEL §1 states them,
as joint forces (``qfrc_applied``) computed from the state at the start of
each MuJoCo step. That is the one difference from the built-in plant, which
evaluates them at each RK4 stage (BENCHMARKS.md gives how far the two tracks
part, and why). The environment must be free (a wall is Teleop's own
model, not MuJoCo's contact).
"""

import argparse
import math
import sys

import mujoco
import numpy as np

from .plant import Plant, State

#: The paper's slave arm and initial state (scenarios/reference.toml's defaults).
PAPER_SLAVE = {
    "m1_kg": 0.5,
    "m2_kg": 1.0,
    "l1_m": 1.0,
    "l2_m": 0.8,
    "g0_m_s2": 9.81,
    "viscous_nms_per_rad": [3.0, 4.0],
    "coulomb_nm": [5.0, 4.0],
    "disturbance_gain": 0.3,
    "initial_q_rad": [0.1 * math.pi, 0.12 * math.pi],
    "initial_qd_rad_s": [0.0, 0.0],
    "substeps": 10,
}

#: A point mass's rotational inertia (kg m²): MuJoCo needs one above zero.
POINT_INERTIA = 1e-9


def mjcf(arm):
    """The MJCF text of the planar two-link arm ``arm`` (keys of ``PAPER_SLAVE``)."""
    l1, l2, m1, m2, g0 = arm["l1_m"], arm["l2_m"], arm["m1_kg"], arm["m2_kg"], arm["g0_m_s2"]
    i = POINT_INERTIA
    return f"""<mujoco model="teleop-two-link">
  <option gravity="0 0 {-g0!r}" integrator="RK4"/>
  <worldbody>
    <body name="link1">
      <joint name="q1" type="hinge" axis="0 -1 0"/>
      <inertial pos="{l1!r} 0 0" mass="{m1!r}" diaginertia="{i} {i} {i}"/>
      <body name="link2" pos="{l1!r} 0 0">
        <joint name="q2" type="hinge" axis="0 -1 0"/>
        <inertial pos="{l2!r} 0 0" mass="{m2!r}" diaginertia="{i} {i} {i}"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


class MujocoArm(Plant):
    """The two-link arm in MuJoCo, friction and disturbance as MODEL §1 states them."""

    def __init__(self, arm=None):
        self.arm = dict(PAPER_SLAVE, **(arm or {}))
        self.model = mujoco.MjModel.from_xml_string(mjcf(self.arm))
        self.data = mujoco.MjData(self.model)
        self.substeps = int(self.arm["substeps"])
        self.data.qpos[:] = self.arm["initial_q_rad"]
        self.data.qvel[:] = self.arm["initial_qd_rad_s"]
        self.k = 0

    def _applied(self, t, tau):
        """``tau - F q' - fc sign(q') - tau_d(t, q, q')`` at the current state."""
        a, q, qd = self.arm, self.data.qpos, self.data.qvel
        viscous, coulomb = np.asarray(a["viscous_nms_per_rad"]), np.asarray(a["coulomb_nm"])
        friction = viscous * qd + coulomb * np.sign(qd)
        disturbance = a["disturbance_gain"] * math.sin(t) * q * qd
        return np.asarray(tau) - friction - disturbance

    def initial(self):
        return State(tuple(self.data.qpos), tuple(self.data.qvel))

    def step(self, tau, dt):
        h = dt / self.substeps
        self.model.opt.timestep = h
        t0 = self.k * dt
        for i in range(self.substeps):
            self.data.qfrc_applied[:] = self._applied(t0 + i * h, tau)
            mujoco.mj_step(self.model, self.data)
        self.k += 1
        # q'' at t_{k+1} with tau_k (MODEL §7 step 1), as the built-in plant reports it.
        self.data.qfrc_applied[:] = self._applied(self.k * dt, tau)
        mujoco.mj_forward(self.model, self.data)
        return State(tuple(self.data.qpos), tuple(self.data.qvel), tuple(self.data.qacc))


def slave_of(path):
    """The slave's arm, initial state and timing of the scenario at ``path``
    (the paper's for what it leaves out). Refuses what this plant cannot model."""
    import tomllib  # Python 3.11+

    with open(path, "rb") as f:
        sc = tomllib.load(f)
    slave = sc.get("slave", {})
    env = slave.get("environment", {}).get("kind", "free")
    if env != "free":
        raise ValueError(f'{path}: slave.environment.kind = "{env}": allowed: "free" (the MuJoCo plant models free motion)')
    plant = slave.get("plant", {}).get("kind", "built-in")
    if plant != "external":
        raise ValueError(f'{path}: slave.plant.kind = "{plant}": allowed: "external" (the run must drive this plant)')
    arm = dict(PAPER_SLAVE)
    arm.update({k: v for k, v in slave.get("arm", {}).items() if k in PAPER_SLAVE})
    for k in ("initial_q_rad", "initial_qd_rad_s"):
        if k in slave:
            arm[k] = slave[k]
    for k in ("substeps",):
        if k in sc:
            arm[k] = sc[k]
    return arm


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m teleop_tap.mujoco_plant", description=__doc__.split("\n\n")[0])
    p.add_argument("scenario", help='the run\'s scenario file (with [slave.plant] kind = "external")')
    p.add_argument("--instance", default="default", help="the run's instance (teleop run --instance)")
    p.add_argument("--timeout", type=float, default=60.0, help="seconds to wait for the run to start")
    args = p.parse_args(argv)
    try:
        arm = slave_of(args.scenario)
    except (OSError, ValueError) as e:
        print(f"mujoco_plant: {e}", file=sys.stderr)
        return 2
    print(f"mujoco_plant: MuJoCo {mujoco.__version__}, the slave of {args.scenario} on instance {args.instance!r}",
          file=sys.stderr)
    ticks = MujocoArm(arm).run("slave", instance=args.instance, start_timeout_s=args.timeout)
    print(f"mujoco_plant: served {ticks} ticks", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
