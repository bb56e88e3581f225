"""Dynamics of Sec. 2.2-2.5 against independent references: Pinocchio's RNEA, energy balance
from link velocities, Newton-Euler of every body, statics, explicit vs implicit form."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import (
    MIXED_LEGS,
    UPS_HOME,
    energy_rate,
    leg_types,
    pin_leg_model,
    random_chain,
    random_inertia,
    ups_robot,
)

import pkmjax as pk
from pkmjax import paper
from pkmjax.dynamics import unified as D
from pkmjax.model import leg_chains as LC
from pkmjax.model import mass
from pkmjax.model import robot as R
from pkmjax.synthesis import fitness as F


@pytest.mark.parametrize("types", ["RRRRRR", "PRRRRR", "RRPRRR", MIXED_LEGS])
def test_leg_rnea_matches_pinocchio(rng, types):
    import pinocchio as pin
    legs = [random_chain(rng, t, f"l{i}") for i, t in enumerate(leg_types(types))]
    base = R.frames_from_list(rng.normal(0, 0.5, (6, 3)), rng.uniform(-np.pi, np.pi, (6, 3)))
    robot = R.make_robot(legs, base, base)
    robot = R.with_inertia(robot, *random_inertia(rng, 6, 6), 1.0, np.zeros(3), np.eye(3))
    q, qd, qdd = (rng.uniform(-2, 2, (6, 6)) for _ in range(3))
    tau, f, mo = pk.dynamics.rnea.leg_rnea(robot, q, qd, qdd)
    rot, _ = pk.kinematics.legs.leg_forward_kinematics(robot, q)
    for leg in range(6):
        model = pin_leg_model(robot, leg)
        data = model.createData()
        tau_pin = pin.rnea(model, data, q[leg], qd[leg], qdd[leg])
        np.testing.assert_allclose(tau[leg], tau_pin, atol=1e-9)
        for j in range(6):
            Rj = np.asarray(rot[leg, j])
            np.testing.assert_allclose(Rj.T @ np.asarray(f[leg, j]), data.f[j + 1].linear, atol=1e-9)
            np.testing.assert_allclose(Rj.T @ np.asarray(mo[leg, j]), data.f[j + 1].angular, atol=1e-9)


def test_tube_inertia_matches_numerical_integration():
    mm = mass.PUBLISHED
    leg = LC.leg_S6RRRRRR10(alpha=(0.3, -1.0, 0.5), a=(0.2, 0.4, 0.1, 0.05, 0.02), d=(0.1, -0.3, 0.2, 0.07))
    robot = R.make_robot(leg, pk.model.couplings.base_circular(1.0), pk.model.couplings.platform_circular(0.3))
    m, com, inertia = mass.tube_inertia(robot, mm)
    Ro, Ri = mm.tube_diameter / 2, mm.tube_diameter / 2 - mm.tube_wall
    off = np.asarray(mass.link_offsets(robot))[0, 1]  # link 2
    L = np.linalg.norm(off)
    # midpoint quadrature of the hollow cylinder along its axis (local z), then rotate
    nr, nphi, nz = 40, 64, 200
    r = Ri + (np.arange(nr) + 0.5) * (Ro - Ri) / nr
    ph = (np.arange(nphi) + 0.5) * 2 * np.pi / nphi
    z = -L / 2 + (np.arange(nz) + 0.5) * L / nz
    rr, pp, zz = np.meshgrid(r, ph, z, indexing="ij")
    dV = rr * (Ro - Ri) / nr * 2 * np.pi / nphi * L / nz
    pts = np.stack([rr * np.cos(pp), rr * np.sin(pp), zz], -1).reshape(-1, 3)
    w = (mm.density * dV).reshape(-1)
    I_loc = np.einsum("k,kij->ij", w, np.einsum("ki,ki->k", pts, pts)[:, None, None] * np.eye(3)
                      - pts[:, :, None] * pts[:, None, :])
    u = off / L
    v = np.cross(u, [1.0, 0, 0]); v /= np.linalg.norm(v)
    Q = np.stack([v, np.cross(u, v), u], -1)  # local -> joint frame
    np.testing.assert_allclose(float(m[0, 1]), w.sum(), rtol=1e-9)
    np.testing.assert_allclose(np.asarray(com[0, 1]), off / 2, atol=1e-15)
    np.testing.assert_allclose(np.asarray(inertia[0, 1]), Q @ I_loc @ Q.T, rtol=2e-3, atol=1e-9)
    assert float(m[0, 5]) == 0.0  # the body after the coupling joint belongs to the platform


def test_platform_disk_and_payload():
    mm = mass.PUBLISHED
    m, c, I = mass.platform_inertia(0.4, mm)
    Rd = 0.2
    md = mm.density * np.pi * Rd**2 * mm.plf_thickness
    np.testing.assert_allclose(float(m), md + 3.0)
    np.testing.assert_allclose(float(I[2, 2]), md * Rd**2 / 2 + 0.4 * 3.0 * 0.06**2)


def _ups_on_reference(max_angle=10.0, ts=0.01):
    robot = ups_robot().replace(world_pos=jnp.array([0.65, 0.35, -1.2]))
    task = pk.task.tasks.make_task(max_angle, ts=ts)
    q0 = pk.kinematics.ik.pose_ik(robot, task.x[0], UPS_HOME, key=jax.random.PRNGKey(0), n_restarts=4).q
    tr = pk.jit(pk.kinematics.ik_trajectory.trajectory_ik, static_argnums=(5,))(robot, task.x, task.xd, task.xdd, q0, task.dt)
    assert int(tr.first_failure) == task.n_samples
    return robot, task, tr


@pytest.fixture(scope="module")
def ups_case():
    robot, task, tr = _ups_on_reference()
    dyn = _inverse_dynamics(robot, tr.q, tr.qd, tr.qdd, task.x, task.xd, task.xdd)
    return robot, task, tr, dyn


_inverse_dynamics = pk.jit(D.inverse_dynamics)


def power_balance_error(robot, task, tr, dyn):
    dE = energy_rate(robot, tr.q, tr.qd, tr.qdd, task.x, task.xd, task.xdd)
    return float(jnp.max(jnp.abs(dE - dyn.power)) / jnp.max(jnp.abs(dyn.power)))


def test_power_balance_ups(ups_case):
    robot, task, tr, dyn = ups_case
    err = power_balance_error(robot, task, tr, dyn)
    print("UPS power balance relative error", err)
    assert err <= 1e-6


def test_every_body_satisfies_newton_euler(ups_case):
    robot, task, tr, dyn = ups_case
    k = np.arange(0, task.n_samples, 97)
    q, qd, qdd = tr.q[k], tr.qd[k], tr.qdd[k]
    x, xd, xdd = task.x[k], task.xd[k], task.xdd[k]
    g = robot.gravity

    def com_and_rot(qq):
        Rl, pl = pk.kinematics.legs.leg_forward_kinematics(robot, qq)
        return pl + jnp.einsum("...mnij,...mnj->...mni", Rl, robot.link_com), Rl, pl

    def vel(qq, qqd):
        return jax.jvp(com_and_rot, (qq,), (qqd,))

    (c, Rl, pl), (dc, dR, _) = jax.vmap(vel)(q, qd)
    # accelerations: differentiate velocities along the motion (q, qd) -> (qd, qdd)
    acc = jax.vmap(lambda a, b, cc: jax.jvp(lambda u, v: vel(u, v)[1], (a, b), (b, cc))[1])(q, qd, qdd)
    ac, ddR = acc[0], acc[1]
    w = lambda W: jnp.stack([W[..., 2, 1], W[..., 0, 2], W[..., 1, 0]], -1)
    om = w(dR @ jnp.swapaxes(Rl, -1, -2))
    # d/dt (dR R^T) = ddR R^T + dR dR^T; its skew part gives omega_dot
    alpha = w(ddR @ jnp.swapaxes(Rl, -1, -2) + dR @ jnp.swapaxes(dR, -1, -2))
    I0 = Rl @ robot.link_inertia @ jnp.swapaxes(Rl, -1, -2)
    F_in = robot.link_mass[..., None] * (ac - g)
    N_in = jnp.einsum("...ij,...j->...i", I0, alpha) + jnp.cross(om, jnp.einsum("...ij,...j->...i", I0, om))
    jf, jm = dyn.joint_force[k], dyn.joint_moment[k]
    fB, mB = dyn.w_B[k][..., :3], dyn.w_B[k][..., 3:]
    # wrench onto body j from its child: -(joint wrench of j+1); the last body gets w_B at E
    pE = pl[..., -1:, :]
    f_child = jnp.concatenate([-jf[..., 1:, :], fB[..., None, :]], -2)
    p_child = jnp.concatenate([pl[..., 1:, :], pE], -2)
    m_child = jnp.concatenate([-jm[..., 1:, :], mB[..., None, :]], -2)
    np.testing.assert_allclose(jf + f_child, F_in, atol=1e-8)
    mom = jm + m_child + jnp.cross(p_child - pl, f_child) - jnp.cross(c - pl, F_in)
    np.testing.assert_allclose(mom, N_in, atol=1e-8)
    # the platform: legs push with -w_B; Newton's law for platform + payload
    cP = lambda xx: xx[:3] + pk.math.rotations.euler_xyz(xx[3:]) @ robot.plf_com
    aP = jax.vmap(lambda a, b, cc: jax.jvp(lambda u, v: jax.jvp(cP, (u,), (v,))[1], (a, b), (b, cc))[1])(x, xd, xdd)
    np.testing.assert_allclose(-fB.sum(-2), robot.plf_mass * (aP - g), atol=1e-8)


def test_statics_coupling_wrenches_carry_the_platform():
    # the bodies inside and after the spherical joint (joints 4-6) massless: the S joint is then
    # a pure ball joint and carries no moment
    robot = ups_robot(seed=3)
    robot = robot.replace(link_mass=robot.link_mass.at[:, 3:].set(0.0),
                          link_inertia=robot.link_inertia.at[:, 3:].set(0.0))
    x = jnp.array([0.02, -0.03, 1.0, 0.1, -0.05, 0.2])
    q = pk.kinematics.ik.pose_ik(robot, x, UPS_HOME).q
    z = jnp.zeros_like(q)
    dyn = D.inverse_dynamics(robot, q, z, z, x, jnp.zeros(6), jnp.zeros(6))
    fB, mB = dyn.w_B[:, :3], dyn.w_B[:, 3:]
    # platform equilibrium: sum of leg forces on it (-fB) plus weight = 0; moments about the com
    np.testing.assert_allclose(fB.sum(0), robot.plf_mass * robot.gravity, atol=1e-9)
    RP = pk.math.rotations.euler_xyz(x[3:])
    com = x[:3] + RP @ robot.plf_com
    rB = x[:3] + robot.plf_pos @ RP.T
    np.testing.assert_allclose((mB + jnp.cross(rB - com, fB)).sum(0), jnp.zeros(3), atol=1e-9)
    # S joints transmit no moment
    np.testing.assert_allclose(mB, 0 * mB, atol=1e-9)


def test_implicit_equals_explicit_form(ups_case):
    robot, task, tr, dyn = ups_case
    f = pk.jit(D.explicit_dynamics)
    for k in (100, 500, 900):
        M, c, g = f(robot, tr.q[k], tr.qd[k], task.x[k], task.xd[k])
        np.testing.assert_allclose(M @ task.xdd[k] + c + g, dyn.tau_x[k], atol=1e-9)
        np.testing.assert_allclose(M, M.T, atol=1e-9)
        assert float(jnp.min(jnp.linalg.eigvalsh(M))) > 0


def test_energy_integration_against_numpy():
    p = np.sin(np.linspace(0, 6, 101)) * 10
    dt = 0.01
    np.testing.assert_allclose(float(D.grid_energy(jnp.asarray(p), dt)), np.trapezoid(np.maximum(p, 0), dx=dt))
    dp = np.stack([p, -p], -1)
    np.testing.assert_allclose(float(D.drive_energy(jnp.asarray(dp), dt)),
                               np.trapezoid(np.maximum(p, 0), dx=dt) + np.trapezoid(np.maximum(-p, 0), dx=dt))


_corner_ik = pk.jit(lambda r, c, k: pk.synthesis.stages.corner_ik(r, c, k, pk.synthesis.types.FitnessSettings(), pk.synthesis.settings.default_limits()))
_traj_ik = pk.jit(pk.kinematics.ik_trajectory.trajectory_ik, static_argnums=(5,))


@pytest.mark.parametrize("name", ["I", "II", "III", "IV"])
def test_power_balance_paper_robots_on_reference_trajectory(name):
    """sum tau_a qd_a = d/dt (kinetic + potential energy) along the reference trajectory."""
    robot = paper.robot_from_vector(name, np.asarray(paper.EXAMPLE_DESIGNS[name]))
    task = pk.task.tasks.make_task(0.0, ts=0.01)
    # the corner solutions the fitness finds for this design (same restart key)
    qc, _ = _corner_ik(robot, task.corners, F.design_key(jnp.asarray(paper.EXAMPLE_DESIGNS[name])))
    tr = _traj_ik(robot, task.x, task.xd, task.xdd, qc[0], task.dt)
    assert int(tr.first_failure) == task.n_samples, f"trajectory IK failed at {int(tr.first_failure)}"
    dyn = _inverse_dynamics(robot, tr.q, tr.qd, tr.qdd, task.x, task.xd, task.xdd)
    err = power_balance_error(robot, task, tr, dyn)
    print(f"robot {name}: power balance relative error {err:.2e}")
    assert err <= 1e-6
