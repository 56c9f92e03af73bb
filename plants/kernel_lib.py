"""Small compiled helpers that robot kernels may call (numba ``njit``; callable from Python too).

Robot kernels must be self-contained so the compiled engine can compile them; a helper
they call must be compiled as well, so the shared ones live here, already ``njit``-ed.
"""
from __future__ import annotations

from numba import njit

_JIT = {"cache": True, "error_model": "numpy", "nogil": True}


@njit(**_JIT)
def solve(A, B):
    """X with A X = B (A n x n, B n x m) by Gaussian elimination with partial pivoting."""
    x = B.copy()
    solve_inplace(A.copy(), x)
    return x


@njit(**_JIT)
def _basis_into(n, s, out):
    """out[0..n] <- the Bernstein basis of degree n at s (products and ratios only: no pow calls)."""
    x = 1.0
    for k in range(n + 1):  # s^k
        out[k] = x
        x *= s
    c, y, r = 1.0, 1.0, 1.0 - s
    for k in range(n + 1):  # binomial(n, k), from the bottom
        out[k] *= c
        c = c * (n - k) / (k + 1)
    for k in range(n, -1, -1):  # (1 - s)^(n - k), from the top
        out[k] *= y
        y *= r


@njit(**_JIT)
def bernstein(M, s, out0, out1, out2):
    """Bernstein basis of degree M at s and its first two derivatives (each length M + 1)."""
    _basis_into(M, s, out0)
    # d/ds: M (B^{M-1}_{k-1} - B^{M-1}_k), in place from the top (out1 holds the degree M-1 basis)
    _basis_into(M - 1, s, out1)
    out1[M] = 0.0
    for k in range(M, -1, -1):
        lower = out1[k - 1] if k >= 1 else 0.0
        out1[k] = M * (lower - out1[k])
    # d2/ds2: M (M - 1) (B^{M-2}_{k-2} - 2 B^{M-2}_{k-1} + B^{M-2}_k), likewise
    if M >= 2:
        _basis_into(M - 2, s, out2)
        out2[M - 1] = 0.0
        out2[M] = 0.0
        c = M * (M - 1)
        for k in range(M, -1, -1):
            b1 = out2[k - 1] if k >= 1 else 0.0
            b2 = out2[k - 2] if k >= 2 else 0.0
            out2[k] = c * (b2 - 2.0 * b1 + out2[k])
    else:
        out2[:] = 0.0


@njit(**_JIT)
def solve_inplace(a, x):
    """x <- a^-1 x (a n x n, x n x m) by Gaussian elimination with partial pivoting; a is overwritten.

    The allocation-free form of ``solve`` for kernels that keep a and x in their workspace.
    """
    n, m = x.shape
    for k in range(n):
        piv = k
        for i in range(k + 1, n):
            if abs(a[i, k]) > abs(a[piv, k]):
                piv = i
        if piv != k:
            for j in range(n):
                a[k, j], a[piv, j] = a[piv, j], a[k, j]
            for j in range(m):
                x[k, j], x[piv, j] = x[piv, j], x[k, j]
        d = a[k, k]
        for i in range(k + 1, n):
            f = a[i, k] / d
            for j in range(k, n):
                a[i, j] -= f * a[k, j]
            for j in range(m):
                x[i, j] -= f * x[k, j]
    for k in range(n - 1, -1, -1):
        for j in range(m):
            s = x[k, j]
            for i in range(k + 1, n):
                s -= a[k, i] * x[i, j]
            x[k, j] = s / a[k, k]
