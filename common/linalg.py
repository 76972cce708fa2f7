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
