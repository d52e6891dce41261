"""The compiled kernels' exp, tanh and logistic function over a whole layer at once: plain
arithmetic with no libm call and no branch, so that LLVM turns each loop into SIMD code (four
doubles at a time on AVX2), while the result is fixed by this source and not by the compiler (no
fast-math flag: a kernel does the same arithmetic compiled fresh or loaded from numba's cache,
alone or inlined into an epoch, at every batch size).

exp is Cody and Waite's reduction x = k ln 2 + r, |r| <= ln 2 / 2, with ln 2 split in two
(fdlibm's), e^r - 1 by its Taylor series to r^13 (Horner), and 2^k written into the exponent bits.
Relative error within 1e-15 of numpy's over [EXP_LOW, EXP_HIGH]; below, where e^x is subnormal,
it is 0; above, infinity; NaN stays NaN (tests/test_vmath.py). tanh x = e / (e + 2) with
e = e^(2x) - 1 taken without forming e^(2x), so it keeps its relative accuracy near 0."""
from __future__ import annotations

import numba
import numpy as np

LN2_HI = 6.93147180369123816490e-01  # ln 2 = LN2_HI + LN2_LO, LN2_HI with 32 trailing zero bits: k LN2_HI is exact
LN2_LO = 1.90821492927058770002e-10
LOG2E = 1.4426950408889634
SHIFT = 6755399441055744.0  # 1.5 * 2^52: x + SHIFT rounds x to an integer held in its low mantissa bits
SHIFT_BITS = 0x4338000000000000  # SHIFT's bits
EXP_LOW, EXP_HIGH = -708.0, 709.78  # e^x is subnormal below EXP_LOW, beyond the largest double above ln(max) = 709.7827
TANH_SAT = 20.0  # |x| beyond: tanh x = +-1 to the last bit (tanh 20 = 1 - 8e-18)


@numba.njit(inline="always")
def _expm1_reduced(r):
    """e^r - 1 for |r| <= ln 2 / 2: its Taylor series to r^13 (the next term is below 4e-18)."""
    q = 1.0 / 6227020800.0  # 1 / 13!
    q = q * r + 1.0 / 479001600.0
    q = q * r + 1.0 / 39916800.0
    q = q * r + 1.0 / 3628800.0
    q = q * r + 1.0 / 362880.0
    q = q * r + 1.0 / 40320.0
    q = q * r + 1.0 / 5040.0
    q = q * r + 1.0 / 720.0
    q = q * r + 1.0 / 120.0
    q = q * r + 1.0 / 24.0
    q = q * r + 1.0 / 6.0
    q = q * r + 0.5
    q = q * r + 1.0
    return q * r


@numba.njit(inline="always")
def _reduce(x, t, i):
    """e^r - 1 for x = k ln 2 + r (x within [EXP_LOW, EXP_HIGH]), with t[i] <- x / ln 2 + SHIFT,
    whose low bits hold k."""
    tk = x * LOG2E + SHIFT
    t[i] = tk
    kf = tk - SHIFT
    return _expm1_reduced((x - kf * LN2_HI) - kf * LN2_LO)


@numba.njit(inline="always")
def _half_two_to_k(t, n):
    """t[i] <- 2^(k_i - 1) for the k_i that `_reduce` left in t[i]'s low bits (2^(k - 1), not 2^k:
    normal for every k of [EXP_LOW, EXP_HIGH], 1024 included)."""
    bits = t.view(np.int64)
    for i in range(n):
        bits[i] = (bits[i] - SHIFT_BITS + 1022) << 52


@numba.njit(inline="always")
def exp_layer(v, t, n):
    """v[:n] <- e^v[:n] in place (module doc); t: float64 scratch of at least n."""
    for i in range(n):
        x = v[i]
        xc = EXP_LOW if x < EXP_LOW else x  # NaN passes both
        xc = EXP_HIGH if xc > EXP_HIGH else xc
        p = 2.0 + 2.0 * _reduce(xc, t, i)  # 2 e^r
        p = 0.0 if x < EXP_LOW else p
        v[i] = np.inf if x > EXP_HIGH else p
    _half_two_to_k(t, n)
    for i in range(n):
        v[i] = v[i] * t[i]


@numba.njit(inline="always")
def sigmoid_layer(v, t, n):
    """v[:n] <- 1 / (1 + e^-v[:n]) in place; t: float64 scratch of at least n."""
    for i in range(n):
        v[i] = -v[i]
    exp_layer(v, t, n)
    for i in range(n):
        v[i] = 1.0 / (1.0 + v[i])


@numba.njit(inline="always")
def tanh_layer(v, t, n):
    """v[:n] <- tanh v[:n] in place (module doc); t: float64 scratch of at least n."""
    for i in range(n):
        x = v[i]
        x = -TANH_SAT if x < -TANH_SAT else x  # NaN passes both
        x = TANH_SAT if x > TANH_SAT else x
        v[i] = _reduce(2.0 * x, t, i)
    _half_two_to_k(t, n)
    for i in range(n):
        s = 2.0 * t[i]  # 2^k
        e = (s - 1.0) + s * v[i]  # e^(2x) - 1: exactly e^r - 1 where k = 0
        v[i] = e / (e + 2.0)

