"""Small dense linear algebra for the compiled kernels: symmetric positive definite inverses
and solves of the sizes a tick needs (3×3, 6×6, 7×7), by Cholesky factorisation.

numpy's LAPACK calls cost about 1.5 µs each in call overhead alone, numba's need SciPy; these
run inside other kernels at the cost of their arithmetic. A matrix that is not positive
definite (a kinematic singularity) gives NaN, which the stations' finiteness checks catch.
"""

from __future__ import annotations

import math

import numpy as np

from common.jit import kernel


@kernel("b1(f8[:, :], f8[:, ::1])")
def cholesky(A, L):
    """Lower-triangular L with L Lᵀ = A (the upper triangle of ``A`` is not read); False, and
    L full of NaN, if A is not positive definite."""
    n = A.shape[0]
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:
            L[:, :] = np.nan
            return False
        d = math.sqrt(s)
        L[j, j] = d
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / d
        for i in range(j):
            L[i, j] = 0.0
    return True


@kernel("b1(f8[:, :], f8[:, ::1], f8[:, ::1])")
def spd_inverse(A, out, L):
    """``out`` = A⁻¹ for symmetric positive definite A (lower triangle read), ``L`` scratch of
    A's shape; False (and NaN) if A is not positive definite."""
    n = A.shape[0]
    if not cholesky(A, L):
        out[:, :] = np.nan
        return False
    # columns of A⁻¹ = L⁻ᵀ L⁻¹ eᵢ by forward then back substitution
    for c in range(n):
        for i in range(n):
            s = 1.0 if i == c else 0.0
            for k in range(i):
                s -= L[i, k] * out[k, c]
            out[i, c] = s / L[i, i]
        for i in range(n - 1, -1, -1):
            s = out[i, c]
            for k in range(i + 1, n):
                s -= L[k, i] * out[k, c]
            out[i, c] = s / L[i, i]
    return True


@kernel("b1(f8[:, :], f8[:], f8[:], f8[:, ::1])")
def spd_solve(A, b, x, L):
    """``x`` = A⁻¹ b for symmetric positive definite A (lower triangle read); False (and NaN)
    if A is not positive definite."""
    n = A.shape[0]
    if not cholesky(A, L):
        x[:] = np.nan
        return False
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * x[k]
        x[i] = s / L[i, i]
    for i in range(n - 1, -1, -1):
        s = x[i]
        for k in range(i + 1, n):
            s -= L[k, i] * x[k]
        x[i] = s / L[i, i]
    return True


@kernel("void(f8[:, ::1], f8[::1], f8[:, ::1])")
def sym_eig3(A, w, V):
    """Eigenvalues ``w`` and eigenvectors (the columns of ``V``) of the symmetric 3×3 ``A``,
    overwritten with its diagonal form, by cyclic Jacobi rotations (converged to rounding in a
    few sweeps for any 3×3)."""
    for i in range(3):
        for j in range(3):
            V[i, j] = 1.0 if i == j else 0.0
    for _ in range(12):
        off = A[0, 1] * A[0, 1] + A[0, 2] * A[0, 2] + A[1, 2] * A[1, 2]
        if off <= 1e-30 * (A[0, 0] * A[0, 0] + A[1, 1] * A[1, 1] + A[2, 2] * A[2, 2]) + 1e-300:
            break
        for p in range(2):
            for q in range(p + 1, 3):
                if A[p, q] == 0.0:
                    continue
                theta = 0.5 * (A[q, q] - A[p, p]) / A[p, q]
                t = (1.0 if theta >= 0.0 else -1.0) / (abs(theta) + math.sqrt(theta * theta + 1.0))
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                for k in range(3):  # A ← A G, then A ← Gᵀ A (G the rotation in the p-q plane)
                    akp, akq = A[k, p], A[k, q]
                    A[k, p] = c * akp - s * akq
                    A[k, q] = s * akp + c * akq
                for k in range(3):
                    apk, aqk = A[p, k], A[q, k]
                    A[p, k] = c * apk - s * aqk
                    A[q, k] = s * apk + c * aqk
                for k in range(3):
                    vkp, vkq = V[k, p], V[k, q]
                    V[k, p] = c * vkp - s * vkq
                    V[k, q] = s * vkp + c * vkq
    for i in range(3):
        w[i] = A[i, i]
