"""Task redundancy of a 3T3R robot on a 3T2R task (pkmjax.task.redundancy): the criterion's
gradient along the closed configuration against central differences with the IK re-solved,
the null-space motion lowering the criterion along the cube path without touching the
prescribed coordinates, the fixed mode, and a consistent, trackable motion."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import UPS_HOME, ups_robot

from pkmjax.kinematics import ik
from pkmjax.kinematics import ik_trajectory as IT
from pkmjax.task import redundancy as RD
from pkmjax.task.tasks import make_task

TIGHT = ik.IKSettings(max_iter=60, tol_trans=1e-13, tol_rot=1e-13)


@pytest.fixture(scope="module")
def case():
    robot = ups_robot().replace(world_pos=jnp.array([0.65, 0.35, -1.2]))
    task = make_task(30.0, ts=0.04)  # the cube with tilted tool axes
    q0 = ik.pose_ik(robot, task.x[0], UPS_HOME, key=jax.random.PRNGKey(0), n_restarts=4,
                    settings=TIGHT).q
    run = jax.jit(lambda r, t, q, k: RD.free_rotation_task(
        r, t, q, RD.RedundancySettings("joint_range", stiffness=k)))
    return robot, task, q0, run(robot, task, q0, 0.0), run(robot, task, q0, 100.0)


@pytest.mark.parametrize("name", RD.CRITERIA)
def test_criterion_gradient_equals_central_differences_with_the_ik_resolved(case, name):
    robot, task, q0, _, _ = case
    x = task.x[40]
    q = ik.pose_ik(robot, x, q0, settings=TIGHT).q
    _, g = RD.criterion_gradient(robot, q, x, name)
    h = 1e-6
    hs = []
    for s in (1, -1):
        xs = x.at[5].add(s * h)
        qs = ik.pose_ik(robot, xs, q, settings=TIGHT).q
        hs.append(float(RD.criterion(robot, qs, xs, name)))
    fd = (hs[0] - hs[1]) / (2 * h)
    assert abs(fd) > 1e-3  # not trivially 0 = 0
    np.testing.assert_allclose(float(g), fd, rtol=1e-5)


def test_fixed_mode_keeps_the_task(case):
    _, task, _, fixed, _ = case
    for a, b in ((fixed.task.x, task.x), (fixed.task.xd, task.xd), (fixed.task.xdd, task.xdd),
                 (fixed.task.corners, task.corners)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_null_space_motion_lowers_the_criterion_and_keeps_the_prescribed_coordinates(case):
    robot, task, q0, fixed, opt = case
    x, xd, xdd = (np.asarray(v) for v in (opt.task.x, opt.task.xd, opt.task.xdd))
    # only the tool rotation moves; the corners follow the path
    for a, b in ((x, task.x), (xd, task.xd), (xdd, task.xdd)):
        np.testing.assert_array_equal(a[:, :5], np.asarray(b)[:, :5])
    np.testing.assert_array_equal(np.asarray(opt.task.corners),
                                  x[np.asarray(task.corner_index)])
    assert np.ptp(x[:, 5] - np.asarray(task.x[:, 5])) > 0.1
    assert float(opt.residual.max()) < 1e-9
    assert float(opt.criterion.max()) < 0.95 * float(fixed.criterion.max())
    assert float(opt.criterion.mean()) < float(fixed.criterion.mean())
    # one motion to second order: the rate is the central difference of the rotation, the
    # acceleration its second difference (what the flip check compares), rates within the
    # limit
    dt, d = task.dt, x[:, 5] - np.asarray(task.x[:, 5])
    r = xd[:, 5] - np.asarray(task.xd[:, 5])
    a = xdd[:, 5] - np.asarray(task.xdd[:, 5])
    np.testing.assert_allclose((d[2:] - d[:-2]) / (2 * dt), r[1:-1], atol=1e-12)
    np.testing.assert_allclose((d[2:] - 2 * d[1:-1] + d[:-2]) / dt**2, a[1:-1], atol=1e-9)
    np.testing.assert_allclose(np.diff(r), dt * (a[:-1] + a[1:]) / 2, atol=1e-12)
    assert np.abs(r).max() <= RD.RedundancySettings().max_rate + 1e-12
    # the 3T3R trajectory IK follows the new task, on the solutions the null-space pass found
    tr = jax.jit(IT.trajectory_ik, static_argnums=(5,))(robot, opt.task.x, opt.task.xd,
                                                         opt.task.xdd, q0, float(task.dt))
    assert int(tr.first_failure) == task.n_samples
    np.testing.assert_allclose(np.asarray(tr.q), np.asarray(opt.q), atol=1e-6)


def test_bad_settings_are_refused():
    with pytest.raises(ValueError, match="unknown criterion 'speed'.*condition"):
        RD.RedundancySettings("speed").validate()
    with pytest.raises(ValueError, match="max_rate > 0"):
        RD.RedundancySettings(max_rate=0.0).validate()


def test_resampled_rotation_follows_a_smooth_offset_along_the_path():
    """A known offset delta(t) = 0.3 sin(2 t) on the cube task at Ts 0.04, resampled onto
    Ts 0.01, whose segments last other times: at every fine sample the offset is the coarse
    one at the coarse time of the same path position (tau, linear between the corners'
    arrivals), its rate delta'(tau) tau' and acceleration delta''(tau) tau'^2 (quintic Hermite
    between the knots: error ~ h^6); the corners carry the coarse corners' offsets; the
    prescribed coordinates stay."""
    coarse, fine = make_task(30.0, ts=0.04), make_task(30.0, ts=0.01)
    t = np.arange(coarse.n_samples) * coarse.dt
    f = lambda t: (0.3 * np.sin(2 * t), 0.6 * np.cos(2 * t), -1.2 * np.sin(2 * t))
    moved = coarse._replace(**{k: jnp.asarray(getattr(coarse, k)).at[:, 5].add(v)
                               for k, v in zip(("x", "xd", "xdd"), f(t))})
    out = RD.resample_rotation(moved, coarse, fine)
    ac = np.asarray(coarse.corner_index) * coarse.dt
    af = np.asarray(fine.corner_index) * fine.dt
    assert np.ptp(ac - af) > 0.05  # the two paths' timing differs
    tf = np.arange(fine.n_samples) * fine.dt
    seg = np.clip(np.searchsorted(af, tf + 1e-12, side="right") - 1, 0,
                  len(ac) - 2)
    slope = np.diff(ac)[seg] / np.diff(af)[seg]
    tau = ac[seg] + (tf - af[seg]) * slope
    d, r, a = f(tau)
    for got, base, want, tol in zip((out.x, out.xd, out.xdd), (fine.x, fine.xd, fine.xdd),
                                    (d, r * slope, a * slope**2), (1e-9, 1e-7, 1e-5)):
        np.testing.assert_allclose(np.asarray(got)[:, 5] - np.asarray(base)[:, 5], want,
                                   atol=tol)
        np.testing.assert_array_equal(np.asarray(got)[:, :5], np.asarray(base)[:, :5])
    np.testing.assert_allclose(np.asarray(out.corners)[:, 5] - np.asarray(fine.corners)[:, 5],
                               f(ac)[0], atol=1e-9)
