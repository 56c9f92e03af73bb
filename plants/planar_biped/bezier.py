"""The Bernstein basis of the Bezier virtual constraints and its derivatives, compiled (numba ``njit``) so the
robot's kernels can call it (callable from Python too)."""

from __future__ import annotations

from numba import njit

_JIT = {"cache": True, "error_model": "numpy", "nogil": True}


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
