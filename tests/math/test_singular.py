"""One-sided Jacobi singular values (pkmjax.math.singular) against numpy's LAPACK SVD."""
import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from pkmjax.math import singular as sg
from pkmjax.math import soa as S

cond_jit = jax.jit(lambda M: sg.condition_number_soa(S.mat_from_last(M)))
sv_jit = jax.jit(lambda M: jnp.stack(sg.singular_values_soa(S.mat_from_last(M)), -1))


def graded(rng, n, k, log_cond):
    """n random k x k matrices U diag(s) V^T with condition numbers 10**log_cond (n,)."""
    U = np.linalg.qr(rng.normal(size=(n, k, k)))[0]
    V = np.linalg.qr(rng.normal(size=(n, k, k)))[0]
    s = 10.0 ** (-log_cond[:, None] * np.linspace(0, 1, k)[None])
    return np.einsum("nij,nj,nkj->nik", U, s, V)


@pytest.mark.parametrize("k", [2, 4, 6, 8])
def test_round_robin_meets_every_pair_once_per_sweep(k):
    """k - 1 rounds of the pairs (0, 1), (2, 3), ... with the permutation after each meet
    all k (k - 1) / 2 pairs once, and bring the columns back to their order."""
    perm, pos, seen = sg.round_robin(k), list(range(k)), []
    for _ in range(k - 1):
        seen += [frozenset((pos[p], pos[p + 1])) for p in range(0, k, 2)]
        pos = [pos[perm[p]] for p in range(k)]
    assert len(seen) == len(set(seen)) == k * (k - 1) // 2
    assert pos == list(range(k))


def test_singular_values_match_lapack():
    """All singular values of random 6 x 6 matrices to 1e-12 relative to the largest."""
    A = np.random.default_rng(0).normal(size=(500, 6, 6))
    s = np.sort(np.asarray(sv_jit(A)), axis=-1)[:, ::-1]
    ref = np.linalg.svd(A, compute_uv=False)
    assert np.max(np.abs(s - ref) / ref[:, :1]) < 1e-12


def test_condition_number_well_conditioned_to_1e10():
    """Random and graded 6 x 6 matrices up to cond 1e3: numpy's SVD-based value to 1e-10."""
    rng = np.random.default_rng(1)
    A = np.concatenate([rng.normal(size=(2000, 6, 6)),
                        graded(rng, 2000, 6, rng.uniform(0, 3, 2000))])
    ref = np.linalg.cond(A)
    c = np.asarray(cond_jit(A))
    ok = ref < 1e3
    assert ok.sum() > 3000
    assert np.max(np.abs(c[ok] / ref[ok] - 1)) < 1e-10


def test_condition_number_ill_conditioned_same_stage_decision():
    """Graded matrices with cond 1e0 .. 1e16 (numpy's own value loses digits up there):
    the stage-9 decision cond > 1e3 is numpy's on every one, and values up to 1e8 agree to
    1e-7 relative."""
    rng = np.random.default_rng(2)
    log_c = np.concatenate([rng.uniform(0, 16, 4000), 3 + rng.uniform(-1e-6, 1e-6, 200)])
    A = graded(rng, len(log_c), 6, log_c)
    ref, c = np.linalg.cond(A), np.asarray(cond_jit(A))
    assert np.all((c > 1e3) == (ref > 1e3))
    mid = ref < 1e8
    assert np.max(np.abs(c[mid] / ref[mid] - 1)) < 1e-7
    assert np.all(np.isfinite(c))


def test_singular_and_non_finite_matrices_give_the_cap():
    """A zero column, a zero matrix, duplicated columns: cond 1e300 (or above 1e15 for the
    duplicate, where round-off leaves a tiny singular value), never NaN; a NaN matrix in
    the batch gives the cap and leaves the others' values unchanged."""
    rng = np.random.default_rng(3)
    A = rng.normal(size=(5, 6, 6))
    A[0, :, 2] = 0.0
    A[1] = 0.0
    A[2, :, 4] = A[2, :, 1]
    A[3, 2, 2] = np.nan
    c = np.asarray(cond_jit(A))
    assert c[0] == 1e300 and c[1] == 1e300 and c[2] > 1e15 and c[3] == 1e300
    assert c[4] == pytest.approx(np.linalg.cond(A[4]), rel=1e-12)
    assert not np.any(np.isnan(c))


@pytest.mark.parametrize("shape", [(5, 5), (3, 3), (6, 3), (3, 6)])
def test_odd_and_rectangular_matrices(shape):
    """Odd sizes (a padding column sits out every round) and rectangular matrices (the
    transpose when there are fewer rows than columns)."""
    A = np.random.default_rng(4).normal(size=(200,) + shape)
    np.testing.assert_allclose(np.asarray(cond_jit(A)), np.linalg.cond(A), rtol=1e-12)


def test_float32_stays_finite():
    """float32: values to float32 accuracy, the cap finite in float32."""
    A = np.random.default_rng(5).normal(size=(300, 6, 6))
    A[0] = 0.0
    c = np.asarray(cond_jit(A.astype(np.float32)))
    assert c.dtype == np.float32 and np.all(np.isfinite(c))
    assert c[0] == np.float32(sg.condition_cap(jnp.float32))
    np.testing.assert_allclose(c[1:], np.linalg.cond(A[1:].astype(np.float32)), rtol=1e-3)


def test_smooth_condition_number_value_and_gradient():
    """The smooth variant equals numpy's cond and its gradient the central finite difference
    of log cond along a random direction."""
    from pkmjax.synthesis.sensitivity import condition_number_smooth
    rng = np.random.default_rng(6)
    A = rng.normal(size=(20, 6, 6))
    np.testing.assert_allclose(np.asarray(condition_number_smooth(jnp.asarray(A))),
                               np.linalg.cond(A), rtol=1e-12)
    f = lambda M: jnp.sum(jnp.log(condition_number_smooth(M)))
    E, h = rng.normal(size=A.shape), 1e-6
    fd = (f(A + h * E) - f(A - h * E)) / (2 * h)
    assert float(jnp.sum(jax.grad(f)(jnp.asarray(A)) * E)) == pytest.approx(float(fd), rel=1e-7)


def test_no_lapack_call_in_the_programs():
    """The compiled condition number (plain and smooth, with its gradient) calls no LAPACK
    routine: the point of the module (jaxlib's CPU runtime can hang on concurrent ones)."""
    from pkmjax.synthesis.sensitivity import condition_number_smooth
    A = jnp.asarray(np.random.default_rng(7).normal(size=(4, 6, 6)))
    texts = [cond_jit.lower(A).compile().as_text(),
             jax.jit(jax.grad(lambda M: jnp.sum(condition_number_smooth(M)))).lower(A)
             .compile().as_text()]
    for t in texts:
        assert re.findall(r'custom_call_target="([^"]+)"', t) == []


def test_dynamics_condition_number_takes_arrays(rng):
    """pkmjax.dynamics.unified.condition_number (the notebooks' entry point) on (..., k, k) arrays."""
    from pkmjax.dynamics import unified as D
    A = rng.normal(size=(3, 4, 6, 6))
    np.testing.assert_allclose(np.asarray(D.condition_number(A)), np.linalg.cond(A), rtol=1e-10)


def test_library_svd_method_equals_jacobi():
    """``method="svd"`` (the default off the CPU) gives the Jacobi values, the cap included."""
    A = np.random.default_rng(6).normal(size=(100, 6, 6))
    A[0] = 0.0
    svd = jax.jit(lambda M: sg.condition_number_soa(S.mat_from_last(M), method="svd"))(A)
    np.testing.assert_allclose(np.asarray(svd), np.asarray(cond_jit(A)), rtol=1e-10)
    with pytest.raises(ValueError, match="use one of auto, jacobi, svd"):
        sg.condition_number_soa(S.mat_from_last(jnp.asarray(A)), method="lapack")


@pytest.mark.parametrize("k", [2, 5, 6])
def test_lu_det_sign_matches_numpy_determinant(k):
    """The sign of det from the unrolled LU's pivots and row exchanges equals the sign of
    numpy's determinant, on random matrices (both signs, row exchanges needed) and on
    graded ones down to condition 1e12."""
    from pkmjax.math import linalg

    rng = np.random.default_rng(k)
    A = np.concatenate([rng.normal(size=(200, k, k)),
                        graded(rng, 100, k, rng.uniform(0, 12, 100))])
    A[::3] = A[::3, ::-1]  # reversed rows: odd permutations, pivots off the diagonal
    sign = jax.jit(lambda M: linalg.lu_det_sign(linalg.lu_factor(S.mat_from_last(M))))(A)
    np.testing.assert_array_equal(np.asarray(sign), np.sign(np.linalg.det(A)))


def test_crosses_singularity_between_well_conditioned_samples():
    """A(t) = R(t) diag(1, t - 0.55) sampled at t = 0, 0.1, ..., 1: every sample has
    cond = 1/|t - 0.55| <= 20, yet det passes zero between t = 0.5 and 0.6; the same path
    shifted off zero (t + 0.6) has the same kind of samples and crosses nothing.  A pair with
    an unsolved sample does not count."""
    t = np.linspace(0.0, 1.0, 11)

    def path(d):
        c, s = np.cos(t), np.sin(t)
        return np.stack([np.stack([c, -s * d], -1), np.stack([s, c * d], -1)], -2)

    A = path(t - 0.55)
    np.testing.assert_allclose(np.asarray(cond_jit(A)), 1.0 / np.abs(t - 0.55), rtol=1e-10)
    sign = np.sign(np.linalg.det(A))
    assert bool(sg.crosses_singularity(sign))
    assert not bool(sg.crosses_singularity(np.sign(np.linalg.det(path(t + 0.6)))))
    assert not bool(sg.crosses_singularity(sign, t < 0.55))  # the IK failed from sample 6 on
    # batch axes after the sample axis: the second path never crosses
    both = np.stack([sign, np.abs(sign)], -1)
    np.testing.assert_array_equal(np.asarray(sg.crosses_singularity(both)), [True, False])
