"""Implicit differentiation of the IK (pkmjax.synthesis.sensitivity.solved_joints) at single poses:
cheap to compile, so it runs in the default suite.  (The full design gradients of energy and
margins are in test_refine.py.)"""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import pkmjax as pk
from pkmjax import paper
from pkmjax.kinematics import closure as K
from pkmjax.math import soa as S
from pkmjax.synthesis.sensitivity import condition_number_smooth, newton_polish, solved_joints
from pkmjax.task.trajectory import cube_corners

SPEC = paper.robot_spec("III")
U0 = jnp.asarray(paper.EXAMPLE_DESIGNS["III"])
X0 = jnp.asarray(cube_corners(0.0)[3])
TIGHT = pk.kinematics.ik.IKSettings(max_iter=60, tol_trans=1e-13, tol_rot=1e-13)


def _robot(u):
    return paper.build_robot(SPEC, paper.physical_parameters(SPEC, u))


@pk.backend.compile.jit
def _ik(u, x, q0):
    r = pk.kinematics.ik.pose_ik(_robot(u), x, q0, settings=TIGHT)
    return r.q, r.success


@pk.backend.compile.jit
def _implicit_q(u, x, q_star):
    """q(u, x) through the implicit function theorem (value: q_star polished)."""
    robot = _robot(u)
    lp, pp = pk.kinematics.legs.leg_params(robot), K.platform_params(robot)
    xs = S.from_last(x)
    stop = jax.lax.stop_gradient
    q0, _ = newton_polish(stop(lp), stop(pp), S.from_last(stop(q_star)), stop(xs), 2)
    return S.to_last(solved_joints(lp, pp, xs, q0))


@pytest.fixture(scope="module")
def solution():
    key = jax.random.PRNGKey(0)
    r = pk.kinematics.ik.pose_ik(_robot(U0), X0, None, key=key, n_restarts=8, settings=TIGHT)
    assert bool(jnp.all(r.success))
    return r.q


@pytest.fixture(scope="module")
def jacobians(solution):
    """dq/du (m, n, n_u) and dq/dx (m, n, 6) of the implicit rule, forward mode, from one
    compiled program (the tests below share it)."""
    return jax.jacfwd(_implicit_q, argnums=(0, 1))(U0, X0, solution)


def test_design_derivative_of_ik_solution_matches_finite_differences(solution, jacobians):
    J = jacobians[0]  # (m, n, n_u)
    h = 1e-5
    for i in range(U0.shape[0]):
        e = jnp.zeros_like(U0).at[i].set(h)
        qp, okp = _ik(U0 + e, X0, solution)
        qm, okm = _ik(U0 - e, X0, solution)
        assert bool(jnp.all(okp)) and bool(jnp.all(okm))
        fd = (qp - qm) / (2 * h)
        err = float(jnp.linalg.norm(J[..., i] - fd) / jnp.maximum(jnp.linalg.norm(fd), 1e-9))
        assert err < 1e-6, (SPEC.variables[i], err)


def test_pose_derivative_equals_full_inverse_jacobian(solution, jacobians):
    """dq/dx by the implicit function theorem must be J~^-1 (eq. 5), computed independently
    from the analytic Phi_q, Phi_x."""
    J = jacobians[1]  # (m, n, 6)
    Jt = K.full_inverse_jacobian(_robot(U0), solution, X0)
    np.testing.assert_allclose(np.asarray(J), np.asarray(Jt), rtol=1e-9, atol=1e-9)


def test_reverse_mode_transposes_the_implicit_rule(solution, jacobians):
    """The gradient of a weighted sum of q in reverse mode equals the forward-mode Jacobian
    contracted with the weights."""
    w = jax.random.normal(jax.random.PRNGKey(1), solution.shape)
    f = lambda u: jnp.sum(w * _implicit_q(u, X0, solution))
    g_rev = jax.grad(f)(U0)
    g_fwd = jnp.tensordot(w, jacobians[0], axes=((0, 1), (0, 1)))
    np.testing.assert_allclose(np.asarray(g_rev), np.asarray(g_fwd), rtol=1e-10, atol=1e-12)
    assert bool(jnp.all(jnp.isfinite(g_rev)))


def test_condition_number_gradient_with_repeated_singular_values():
    """diag(2, 2, 1, 1): both extreme singular values are double.  The SVD's derivative has
    1/(s_i^2 - s_j^2) terms there; the Rayleigh-quotient form stays finite and exact along a
    perturbation that keeps the structure (scaling the first block)."""
    A = jnp.diag(jnp.array([2.0, 2.0, 1.0, 1.0]))
    E = jnp.diag(jnp.array([1.0, 1.0, 0.0, 0.0]))
    c, dc = jax.jvp(lambda t: condition_number_smooth(A + t * E), (0.0,), (1.0,))
    assert float(c) == pytest.approx(2.0) and float(dc) == pytest.approx(1.0)
    g = jax.grad(lambda M: condition_number_smooth(M))(A)
    assert bool(jnp.all(jnp.isfinite(g)))
