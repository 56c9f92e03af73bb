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
