"""MuJoCo export of lower-mobility robots (pkmjax.io.mjcf with a mobility class) against
MuJoCo's own equations: the welds closed at pkmjax's trajectory IK (the free tool rotation
of 3T2R included), the actuator forces of MuJoCo's mass matrix, bias forces and weld
Jacobian by virtual work equal to pkmjax's class dynamics, and the forward simulation with
the feed-forward of the Delta along a pick-and-place cycle and of the 5-RPUR (3T2R,
overconstrained welds, an actuated inertia coupled 1e4:1) along a five-axis path."""
import jax
import numpy as np
import pytest

from pkmjax.io import mjcf as export
from pkmjax.io import mujoco_check as MC
from pkmjax.io import simulate as SIM
from pkmjax.kinematics import ik
from pkmjax.kinematics import mobility_ik as MIK
from pkmjax.kinematics.ik_trajectory import PosePath
from pkmjax.model import lower_mobility as LM
from pkmjax.task import tasks
from pkmjax.task.trajectory import pick_and_place_corners

mujoco = pytest.importorskip("mujoco")

TIGHT = ik.IKSettings(max_iter=80, tol_trans=1e-12, tol_rot=1e-12)
DT = 1e-3


def _reference(robot, cls, path):
    """The exported robot's class trajectory IK and inverse dynamics along ``path``."""
    re = export.exported_robot(robot)
    start = MIK.pose_ik(re, path.x[0], None, cls, key=jax.random.PRNGKey(0), n_restarts=24,
                        settings=TIGHT)
    assert np.all(np.asarray(start.success))
    return SIM.reference(re, path, start.q, cls, start.x)


def _model(robot, cls, ref):
    return mujoco.MjModel.from_xml_string(export.to_mjcf(robot, ref.q[0], cls=cls,
                                                         timestep=ref.dt))


@pytest.fixture(scope="module")
def delta():
    """A Delta (3-RUU) with 1 kg links along the 25 / 305 / 25 mm cycle at MuJoCo's step."""
    robot = LM.with_uniform_links(LM.delta_ruu())
    task = tasks.make_task(corners=pick_and_place_corners(start=(-0.1525, 0.0, -0.45)), ts=DT)
    ref = _reference(robot, "3T0R", task)
    return ref, _model(robot, "3T0R", ref)


def test_delta_export_closes_its_loops_with_pkmjaxs_actuator_forces(delta):
    ref, M = delta
    assert (M.nv, M.nu, M.neq) == (15, 9, 2)  # 3 legs x 5 joints; 3 motors, kp, kv; 2 welds
    k = slice(None, None, 60)
    assert np.all(MC.closure_errors(M, ref.x[k], ref.q[k]) < 1e-9)
    assert MC.actuator_force_error(M, ref.q[k], ref.qd[k], ref.qdd[k], ref.tau[k]) < 1e-8


def test_delta_export_tracks_the_pick_and_place_cycle_with_the_feed_forward(delta):
    ref, M = delta
    sim = SIM.simulate(M, ref, feed_forward=True)
    s = sim.summary(ref)
    assert sim.within(), s
    assert s["position_mm"] < 0.2 and s["force_deviation"] < 0.2, s
    without = SIM.simulate(M, ref, feed_forward=False).summary(ref)
    assert without["position_mm"] > 10 * s["position_mm"], without  # the PD alone lags


def _sine(x0, amp, w=2.0, duration=1.5, dt=0.05):
    t = np.arange(0.0, duration + dt / 2, dt)[:, None]
    x0, amp = np.asarray(x0, float), np.asarray(amp, float)
    return PosePath(x0 + amp * np.sin(w * t), amp * w * np.cos(w * t),
                    -amp * w**2 * np.sin(w * t), dt)


def test_overconstrained_3t2r_export_closes_its_loops_with_pkmjaxs_actuator_forces():
    """The 5-RPUR (legs of five joints welded on all six rows: 24 weld rows for 20
    independent constraints, so the weld forces are not unique; the actuator forces by
    virtual work are); its free tool rotation moves, and MuJoCo's platform with it."""
    robot = LM.with_uniform_links(LM.rpur_3t2r(), seed=4)
    ref = _reference(robot, "3T2R", _sine([0.0, 0.0, 0.6, 0.15, -0.12, 0.0],
                                          [0.04, -0.03, 0.05, 0.08, 0.06, 0.0]))
    M = _model(robot, "3T2R", ref)
    assert (M.nv, M.neq) == (25, 4)
    assert np.ptp(ref.x[:, 5]) > 1e-3
    assert np.all(MC.closure_errors(M, ref.x, ref.q) < 1e-9)
    assert MC.actuator_force_error(M, ref.q, ref.qd, ref.qdd, ref.tau) < 1e-8


def test_overconstrained_3t2r_export_tracks_a_five_axis_path_with_the_feed_forward():
    """The 5-RPUR along a sine in its five coordinates at MuJoCo's 1 ms step (condition
    number up to 670): the export's controller (pkmjax's forces as feed-forward, the PD
    gains of the drives' apparent inertia, pkmjax.io.mjcf.pd_gains) tracks within the
    tolerances; the PD loop alone does not follow."""
    robot = LM.with_uniform_links(LM.rpur_3t2r(), seed=4)
    ref = _reference(robot, "3T2R", _sine([0.0, 0.0, 0.6, 0.15, -0.12, 0.0],
                                          [0.04, -0.03, 0.05, 0.08, 0.06, 0.0], duration=1.0,
                                          dt=DT))
    M = _model(robot, "3T2R", ref)
    sim = SIM.simulate(M, ref, feed_forward=True)
    s = sim.summary(ref)
    assert sim.within() and s["position_mm"] < 0.05 and s["force_deviation"] < 0.05, s
    without = SIM.simulate(M, ref, feed_forward=False).summary(ref)
    assert without["position_mm"] > 100 * s["position_mm"], without
