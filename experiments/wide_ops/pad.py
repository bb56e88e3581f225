"""A check of the distinct-kernel model on the real stage, not a proposal: pkmjax's own SoA
corner IK, but the corners after the first are solved with their 2 starts padded to the first
corner's 7 (5 NaN starts, frozen: never iterated, never chosen), so that both solver
instances run on the same (7, P*m) shape and share their kernels.  Same results by
construction; more run time (the scan corners carry 3.5x the elements)."""
from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np


def swarm_corner_ik(robots, corners, keys, st, lim, hopeless):
    from pkmjax.kinematics.ik import pose_ik_soa, random_joint_values
    from pkmjax.synthesis.checks import corner_failed
    from pkmjax.synthesis.stages import _corner_sweep
    from pkmjax.synthesis.swarm import swarm_legs
    P, m, n = hopeless.shape[0], robots.n_legs, robots.n_joints
    dtype = robots.dh_a.dtype
    lp, pp, limits = swarm_legs(robots, st.corner_ik)
    pris = jnp.asarray(np.tile(robots.prismatic, (P, 1)), dtype)
    to_legs = lambda d: jnp.repeat(d, m)
    per_design = lambda v: v.reshape((P, m) + v.shape[1:])
    S_full = 1 + st.corner_restarts_first

    def solve(x, q_prev, k, first, frozen):
        R = st.corner_restarts_first if first else st.corner_restarts
        q0 = jnp.zeros((P * m, n), dtype) if q_prev is None else q_prev
        qr = jax.vmap(lambda r, kk: random_joint_values(r, kk, (R,)))(robots, k)
        qr = jnp.moveaxis(qr, 0, 1).reshape(R, P * m, n)
        starts = jnp.concatenate([q0[None], qr], 0) if R > 0 else q0[None]
        fz = jnp.broadcast_to(to_legs(frozen), (starts.shape[0], P * m))
        pad = S_full - starts.shape[0]
        if pad:
            starts = jnp.concatenate([starts, jnp.full((pad, P * m, n), jnp.nan, dtype)], 0)
            fz = jnp.concatenate([fz, jnp.ones((pad, P * m), bool)], 0)
        return pose_ik_soa(lp, pp, limits, pris, starts, jnp.asarray(x, dtype), st.corner_ik, fz)

    failed_of = lambda phi: jax.vmap(lambda p: corner_failed(p, lim))(per_design(phi))
    keys_k = jnp.moveaxis(jax.vmap(lambda k: jax.random.split(k, corners.shape[0]))(keys), 0, 1)
    q, phi = _corner_sweep(solve, failed_of, corners, keys_k, hopeless)
    back = lambda v: jnp.moveaxis(v.reshape((v.shape[0], P, m) + v.shape[2:]), 1, 0)
    return back(q), back(phi)


def swarm_corners(robots, task, lim, st, keys, r_base, r_plf):
    from pkmjax.synthesis.checks import reach_violations
    from pkmjax.synthesis.stages import corner_stage
    rho1, rho2 = jax.vmap(lambda r, a, b: reach_violations(r, task, a, b))(robots, r_base, r_plf)
    qc, phic = swarm_corner_ik(robots, task.corners, keys, st, lim, (rho1 > 0) | (rho2 > 0))
    return jax.vmap(lambda r, a, b, q, p: corner_stage(r, lim, a, b, q, p))(
        robots, rho1, rho2, qc, phic)
