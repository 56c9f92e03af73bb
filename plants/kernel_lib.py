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
    n, m = B.shape
    a = A.copy()
    x = B.copy()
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
    return x


@njit(**_JIT)
def bernstein(M, s, out0, out1, out2):
    """Bernstein basis of degree M at s and its first two derivatives (each length M + 1)."""
    for k in range(M + 1):
        c = 1.0
        for j in range(1, k + 1):
            c = c * (M - k + j) / j
        out0[k] = c * s ** k * (1.0 - s) ** (M - k)
    # Derivatives through the degree M-1 and M-2 bases.
    out1[:] = 0.0
    out2[:] = 0.0
    for k in range(M):
        c = 1.0
        for j in range(1, k + 1):
            c = c * (M - 1 - k + j) / j
        b = c * s ** k * (1.0 - s) ** (M - 1 - k)
        out1[k + 1] += M * b
        out1[k] -= M * b
    for k in range(M - 1):
        c = 1.0
        for j in range(1, k + 1):
            c = c * (M - 2 - k + j) / j
        b = c * s ** k * (1.0 - s) ** (M - 2 - k) * M * (M - 1)
        out2[k + 2] += b
        out2[k + 1] -= 2.0 * b
        out2[k] += b
