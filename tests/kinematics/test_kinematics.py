"""Kinematics of Sec. 2.1 against independent references: Pinocchio, closed forms, finite
differences."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import MIXED_LEGS, UPS_HOME, leg_types, pin_leg_model, random_chain, ups_robot

import pkmjax as pk
from pkmjax.model import robot as R

# the last entry gives each leg its own joint types
CHAINS = ["RRRRRR", "PRRRRR", "RRPRRR", "RPRPRR", MIXED_LEGS]


def _random_robot(rng, types):
    legs = [random_chain(rng, t, name=f"leg{i}") for i, t in enumerate(leg_types(types))]
    base = R.frames_from_list(rng.normal(0, 0.5, (6, 3)), rng.uniform(-np.pi, np.pi, (6, 3)))
    plf = R.frames_from_list(rng.normal(0, 0.2, (6, 3)), rng.uniform(-np.pi, np.pi, (6, 3)))
    return R.make_robot(legs, base, plf, world_pos=(0.1, -0.2, 0.3))


@pytest.mark.parametrize("types", CHAINS)
def test_leg_fk_and_jacobian_match_pinocchio(rng, types):
    import pinocchio as pin
    robot = _random_robot(rng, types)
    # shift world pose to zero: pkmjax reports frames in the robot base frame 0
    robot = robot.replace(world_pos=jnp.zeros(3))
    q = rng.uniform(-np.pi, np.pi, (6, 6))
    rot, pos = pk.kinematics.legs.leg_forward_kinematics(robot, q)
    J = pk.kinematics.legs.leg_geometric_jacobian(robot, q)
    for leg in range(6):
        model = pin_leg_model(robot, leg)
        data = model.createData()
        pin.forwardKinematics(model, data, q[leg])
        pin.computeJointJacobians(model, data, q[leg])
        for j in range(6):
            M = data.oMi[j + 1]
            np.testing.assert_allclose(rot[leg, j], M.rotation, atol=1e-10)
            np.testing.assert_allclose(pos[leg, j], M.translation, atol=1e-10)
        Jp = pin.getJointJacobian(model, data, 6, pin.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(J[leg], Jp, atol=1e-10)


@pytest.mark.parametrize("types", ["RRRRRR", MIXED_LEGS])
def test_joint_transforms_compose_to_the_leg_frames(rng, types):
    """The relative DH transforms of every joint, chained from the base frame, give the joint
    frames of leg_frames_soa (checked against Pinocchio above), for a batch of poses."""
    from pkmjax.math import soa as S
    robot = _random_robot(rng, types)
    lp = pk.kinematics.legs.leg_params(robot)
    q = S.from_last(jnp.asarray(rng.uniform(-1, 1, (3, 6, 6))))
    frames = pk.kinematics.legs.leg_frames_soa(lp, q)
    R, p = lp.base_rot, lp.base_pos
    for (Rj, pj), (Rf, pf) in zip(pk.kinematics.legs.joint_transforms_soa(lp, q), frames):
        R, p = S.mm(R, Rj), S.vadd(p, S.mv(R, pj))
        assert jnp.shape(p[0]) == (3, 6)
        np.testing.assert_allclose(S.mat_to_last(R), S.mat_to_last(Rf), atol=1e-12)
        np.testing.assert_allclose(S.to_last(p), np.broadcast_to(S.to_last(pf), (3, 6, 3)),
                                   atol=1e-12)
    # the public API has the batch shape everywhere (frame 1's origin does not move with q)
    rot, pos = pk.kinematics.legs.leg_forward_kinematics(robot, S.to_last(q))
    assert rot.shape == (3, 6, 6, 3, 3) and pos.shape == (3, 6, 6, 3)
    np.testing.assert_allclose(pos[1], pk.kinematics.legs.leg_forward_kinematics(robot, S.to_last(q)[1])[1])


def test_ups_actuated_joints_equal_closed_form_leg_lengths():
    robot = ups_robot(inertia=False)
    key = jax.random.PRNGKey(0)
    k1, k2 = jax.random.split(key)
    n = 1000
    pos = jax.random.uniform(k1, (n, 3), minval=jnp.array([-0.15, -0.15, 0.8]),
                             maxval=jnp.array([0.15, 0.15, 1.2]))
    ang = jax.random.uniform(k2, (n, 3), minval=-0.25, maxval=0.25)
    x = jnp.concatenate([pos, ang], -1)
    q0 = jnp.broadcast_to(jnp.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0]), (6, 6))
    res = pk.jit(lambda r, x: pk.kinematics.ik.pose_ik(r, x, q0, key=jax.random.PRNGKey(1), n_restarts=2))(robot, x)
    assert bool(jnp.all(res.success)), f"{int(jnp.sum(~res.success))} legs did not converge"
    Rp = pk.math.rotations.euler_xyz(x[:, 3:])
    length = jnp.linalg.norm(x[:, None, :3] + jnp.einsum("nij,mj->nmi", Rp, robot.plf_pos)
                             - robot.base_pos[None], axis=-1)
    np.testing.assert_allclose(res.q[..., 2], length, atol=1e-9)


def _central(f, x0, h):
    cols = []
    for k in range(x0.size):
        e = np.zeros(x0.size)
        e[k] = h
        e = e.reshape(x0.shape)
        cols.append((f(x0 + e) - f(x0 - e)) / (2 * h))
    return np.stack(cols, -1)


@pytest.mark.parametrize("types", ["RRRRRR", "PRRRRR", MIXED_LEGS])
def test_constraint_gradients_match_finite_differences(rng, types):
    robot = _random_robot(rng, types)
    q = rng.uniform(-1, 1, (6, 6))
    x = np.array([0.1, 0.2, 0.4, 0.3, -0.2, 0.5])
    Pq, Px = pk.kinematics.closure.constraint_jacobians(robot, q, x)
    for leg in range(6):
        f = lambda qi: np.asarray(pk.kinematics.closure.constraints(robot, np.asarray(q).copy().__setitem__ if False else
                                                                    np.concatenate([q[:leg], qi[None], q[leg + 1:]]), x))[leg]
        np.testing.assert_allclose(Pq[leg], _central(f, q[leg], 1e-6), atol=1e-7)
    fx = lambda xx: np.asarray(pk.kinematics.closure.constraints(robot, q, xx))
    np.testing.assert_allclose(Px, _central(fx, x, 1e-6), atol=1e-7)


def _ups_trajectory(T=1.0, dt=0.01):
    def pose(t):
        return jnp.stack([0.05 * jnp.sin(2 * t), 0.04 * jnp.cos(3 * t) - 0.04, 1.0 + 0.05 * jnp.sin(t),
                          0.1 * jnp.sin(t), 0.05 * jnp.cos(2 * t) - 0.05, 0.2 * jnp.sin(1.5 * t)])
    t = jnp.arange(0, T, dt)
    return (jax.vmap(pose)(t), jax.vmap(jax.jacfwd(pose))(t),
            jax.vmap(jax.jacfwd(jax.jacfwd(pose)))(t), dt, pose)


def test_inverse_jacobian_and_its_time_derivative_match_finite_differences():
    robot = ups_robot()
    x, xd, xdd, dt, pose = _ups_trajectory()
    k = 37
    res = pk.kinematics.ik.pose_ik(robot, x[k], UPS_HOME)
    assert bool(jnp.all(res.success))
    q = res.q
    Jt = pk.kinematics.closure.full_inverse_jacobian(robot, q, x[k])
    # J~^-1 = -(dPhi/dq)^-1 dPhi/dx  against FD of the IK solution map x -> q(x)
    tight = pk.kinematics.ik.IKSettings(tol_trans=1e-13, tol_rot=1e-13)
    solve_j = pk.jit(lambda xx: pk.kinematics.ik.pose_ik(robot, xx, q, settings=tight).q)
    solve = lambda xx: np.asarray(solve_j(xx))
    np.testing.assert_allclose(Jt, _central(solve, np.asarray(x[k]), 1e-6), atol=1e-6)
    # time derivative along the motion: d/dt J~^-1(q(t), x(t)) xd against FD in time
    h = 1e-5
    qd = jnp.einsum("mjk,k->mj", Jt, xd[k])

    def Jt_at(tt_shift):
        xs = pose(k * dt + tt_shift)
        qs = solve_j(xs)
        return pk.kinematics.closure.full_inverse_jacobian(robot, qs, xs)
    Jdot_fd = (Jt_at(h) - Jt_at(-h)) / (2 * h)
    term = pk.kinematics.closure.inverse_jacobian_dot_xd(robot, q, x[k], xd[k])
    np.testing.assert_allclose(term, jnp.einsum("mjk,k->mj", Jdot_fd, xd[k]), atol=1e-6)
    # and the full eq. (7)
    qdd = pk.kinematics.closure.joint_accelerations(robot, q, x[k], xd[k], xdd[k])
    np.testing.assert_allclose(qdd, jnp.einsum("mjk,k->mj", Jt, xdd[k]) + term, atol=1e-12)
    assert qd.shape == (6, 6)



def _rotated_robot(rng, types):
    """A random robot whose base (world), end-effector and coupling frames are all rotated."""
    legs = [random_chain(rng, t, name=f"leg{i}") for i, t in enumerate(leg_types(types))]
    base = R.frames_from_list(rng.normal(0, 0.5, (6, 3)), rng.uniform(-np.pi, np.pi, (6, 3)))
    plf = R.frames_from_list(rng.normal(0, 0.2, (6, 3)), rng.uniform(-np.pi, np.pi, (6, 3)))
    return R.make_robot(legs, base, plf, world_pos=(0.1, -0.2, 0.3),
                        world_rot=pk.math.rotations.euler_xyz(jnp.array([0.3, -0.2, 0.5])),
                        ee_pos=(0.02, -0.01, 0.05),
                        ee_rot=pk.math.rotations.euler_xyz(jnp.array([-0.4, 0.1, 0.7])))


@pytest.mark.parametrize("types", CHAINS)
def test_constraint_second_derivative_matches_forward_over_forward_autodiff(rng, types):
    """The analytic h of eq. (7) (velocity-product recursion) against jvp-of-jvp of the
    residual, at arbitrary (not solved) q, so Phi_r != 0 and every term of h_r counts; base,
    world and end-effector frames rotated."""
    from pkmjax.kinematics import closure as K
    from pkmjax.math import soa as S
    robot = _rotated_robot(rng, types)
    lp, pp = pk.kinematics.legs.leg_params(robot), K.platform_params(robot)
    B = 4
    q = S.from_last(jnp.asarray(rng.uniform(-np.pi, np.pi, (B, 6, 6))))
    qd = S.from_last(jnp.asarray(rng.uniform(-2, 2, (B, 6, 6))))
    x = S.from_last(jnp.asarray(rng.uniform(-0.6, 0.6, (B, 6))))
    xd = S.from_last(jnp.asarray(rng.uniform(-1.5, 1.5, (B, 6))))
    f = lambda qq, xx: K.constraint_residual_soa(lp, pp, qq, xx)
    first = lambda qq, xx: jax.jvp(f, (qq, xx), (qd, xd))[1]
    h_auto = jnp.stack(jax.jvp(first, (q, x), (qd, xd))[1], -1)
    h = jnp.stack(K.constraint_second_derivative_soa(lp, pp, q, qd, x, xd), -1)
    assert float(jnp.max(jnp.abs(h_auto))) > 1.0  # the check is not vacuous
    np.testing.assert_allclose(h, h_auto, rtol=0, atol=1e-10 * float(jnp.max(jnp.abs(h_auto))))


def test_constraint_rate_from_pose_rates_equals_dphi_dx_times_xd(rng):
    """The trajectory scan's shortcut dPhi/dx xd (from R0^T xd_t and the platform's angular
    velocity) against the full analytic dPhi/dx of the constraint evaluation."""
    from pkmjax.kinematics import closure as K
    from pkmjax.math import linalg
    from pkmjax.math import soa as S
    robot = _rotated_robot(rng, "RPRPRR")
    lp, pp = pk.kinematics.legs.leg_params(robot), K.platform_params(robot)
    q = S.from_last(jnp.asarray(rng.uniform(-np.pi, np.pi, (5, 6, 6))))
    x = S.from_last(jnp.asarray(rng.uniform(-0.6, 0.6, (5, 6))))
    xd = S.from_last(jnp.asarray(rng.uniform(-1.5, 1.5, (5, 6))))
    plat = K.platform_pose_soa(pp, x)
    ev = K.evaluate_constraints_soa(lp, pp, q, x, plat)
    fast = jnp.stack(jnp.broadcast_arrays(*K.constraint_rate_soa(ev, plat,
                                                                 K.pose_rates_soa(pp, plat, xd))), -1)
    full = jnp.stack(linalg.matvec(ev.phi_x, tuple(c[..., None] for c in xd)), -1)
    assert float(jnp.max(jnp.abs(full))) > 0.1
    np.testing.assert_allclose(fast, full, rtol=0, atol=1e-12)

@pytest.fixture(scope="module")
def ups_traj():
    robot = ups_robot()
    x, xd, xdd, dt, _ = _ups_trajectory(T=2.0)
    q0 = pk.kinematics.ik.pose_ik(robot, x[0], UPS_HOME).q
    tr = pk.jit(pk.kinematics.ik_trajectory.trajectory_ik, static_argnums=(5,))(robot, x, xd, xdd, q0, dt)
    return robot, x, xd, xdd, dt, tr


def test_trajectory_ik_velocities_match_finite_differences(ups_traj):
    robot, x, xd, xdd, dt, tr = ups_traj
    assert bool(jnp.all(tr.success)) and int(tr.first_failure) == x.shape[0]
    assert float(jnp.max(tr.phi_max)) < 1e-9
    qd_fd = (tr.q[2:] - tr.q[:-2]) / (2 * dt)
    qdd_fd = (tr.qd[2:] - tr.qd[:-2]) / (2 * dt)
    # central differences carry an O(dt^2) truncation error: bound it by the third derivative
    q3 = jnp.max(jnp.abs(jnp.diff(tr.qdd, axis=0))) / dt
    assert float(jnp.max(jnp.abs(qd_fd - tr.qd[1:-1]))) <= q3 * dt**2 / 6 * 2 + 1e-8
    q4 = jnp.max(jnp.abs(jnp.diff(tr.qdd, 2, axis=0))) / dt**2
    assert float(jnp.max(jnp.abs(qdd_fd - tr.qdd[1:-1]))) <= q4 * dt**2 / 6 * 2 + 1e-6
    # warm start (8) needs few iterations
    assert int(jnp.max(tr.iterations[1:])) <= 3


def test_batched_designs_equal_one_call_per_design():
    robots = [ups_robot(r_base=rb, r_plf=rp, inertia=False) for rb, rp in [(1.0, 0.5), (1.2, 0.4), (0.9, 0.6)]]
    batch = R.stack_robots(robots)
    x = jnp.array([0.03, -0.02, 1.05, 0.05, 0.1, -0.1])
    f = pk.jit(lambda r: pk.kinematics.ik.pose_ik(r, x, UPS_HOME))
    out_b = jax.vmap(f)(batch)
    for i, r in enumerate(robots):
        out = f(r)
        np.testing.assert_array_equal(np.asarray(out.success), np.asarray(out_b.success[i]))
        np.testing.assert_allclose(out.q, out_b.q[i], rtol=0, atol=1e-14)


def test_unreachable_pose_reports_failure_with_finite_values():
    robot = ups_robot(inertia=False)
    x = jnp.array([5.0, 0.0, 9.0, 0.0, 0.0, 0.0])  # far beyond the prismatic limits
    xs = jnp.stack([x, jnp.full(6, jnp.nan), jnp.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])])
    res = pk.kinematics.ik.pose_ik(robot, xs, UPS_HOME, key=jax.random.PRNGKey(0), n_restarts=3)
    for v in res:
        assert bool(jnp.all(jnp.isfinite(v)))
    # the unreachable pose and the NaN pose fail honestly; the reachable one succeeds
    assert res.pose_success.tolist() == [False, False, True]


def test_restarts_stop_once_an_earlier_start_converged_and_frozen_poses_do_not_move(rng):
    """pose_ik stops a random restart as soon as an earlier start of the same leg has
    converged (it can no longer be chosen): the chosen solutions must equal those of every
    start iterating to the end, with fewer iterations; frozen poses are not iterated."""
    from pkmjax.kinematics import closure as Kin
    from pkmjax.kinematics import ik
    from pkmjax.math import soa as S
    robot = ups_robot(inertia=False)
    x = jnp.array([0.03, -0.02, 1.05, 0.05, 0.1, -0.1])
    st = ik.IKSettings(max_iter=15)  # few iterations: some random starts do not converge
    key = jax.random.PRNGKey(3)
    n_restarts = 5
    res = ik.pose_ik(robot, x, None, key=key, n_restarts=n_restarts, settings=st)

    # reference: every start iterates to the end, then the same choice rule
    starts = jnp.concatenate([jnp.zeros((1, 6, 6)),
                              ik.random_joint_values(robot, key, (n_restarts,))], 0)
    lp, pp = pk.kinematics.legs.leg_params(robot), Kin.platform_params(robot)
    xs = jnp.broadcast_to(x, (n_restarts + 1, 6))
    q, ev, conv, its = ik.solve_soa(lp, pp, S.from_last(starts), S.from_last(xs),
                                    ik._step_limits(robot, st), st, starts_axis=False)
    conv = np.asarray(conv)
    assert conv.any(axis=0).sum() >= 2, "test needs legs that converge"
    first = np.argmax(conv, axis=0)
    qa = np.asarray(S.to_last(q))
    pris = np.asarray(robot.prismatic, float)
    for leg in np.nonzero(conv.any(axis=0))[0]:
        expect = np.asarray(ik._wrap(jnp.asarray(qa[first[leg], leg]), jnp.asarray(pris[leg])))
        np.testing.assert_array_equal(np.asarray(res.q[leg]), expect)
    assert np.array_equal(np.asarray(res.success), conv.any(axis=0))
    # total work with early stopping is smaller whenever a later start was still running
    _, _, _, its_stop = ik.solve_soa(lp, pp, S.from_last(starts), S.from_last(xs),
                                     ik._step_limits(robot, st), st, starts_axis=True)
    assert int(jnp.sum(its_stop)) < int(jnp.sum(its))

    frozen = ik.pose_ik(robot, jnp.stack([x, x]), None, key=key, n_restarts=2, settings=st,
                        frozen=jnp.array([True, False]))
    assert int(jnp.max(frozen.iterations[0])) == 0
    assert int(jnp.max(frozen.iterations[1])) > 0
