"""Compiled atan, sin and cos for the kernel's hot path, accurate to a few ulps.

glibc's atan/sin/cos cost 10-20 ns a call from numba; the slip RHS needs seven arctangents,
four sines and a cosine, so libm alone would cost ~150 ns per evaluation. These versions use
the classical argument reductions (atan: 1/x beyond tan 3π/8, (x−1)/(x+1) beyond tan π/8;
sincos: k·π/2 with a three-part Cody-Waite π/2; sin alone: k·π with the same parts doubled)
and polynomials: a degree-10 Chebyshev fit of (atan t − t)/t³ in t² on [0, tan²(π/8)] (fit
error 3e-17, computed with mpmath.chebyfit at 40 digits), the Taylor series of sin and cos on
[−π/4, π/4] for sincos (truncation below 1e-17), and that of sin on [−π/2, π/2] to x²¹ for sin
alone (truncation 1.2e-18), which then evaluates one polynomial instead of two. Every Horner
step is one FMA (:func:`fma`; numba contracts no ``a·b + c`` itself), rounded once. The tests
compare them with numpy over wide ranges (max error a few 1e-16: 2 ulps for sin near ±π/2).
"""

from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

_ATAN_POLY = (
    -0.01917688711906226,
    0.03923165829558719,
    -0.0508544973794026,
    0.0585814891280221,
    -0.06664511447381948,
    0.07692183190826087,
    -0.09090904578123903,
    0.11111111015256361,
    -0.14285714284666542,
    0.1999999999999552,
    -0.3333333333333333,
)
_TAN_3PI_8 = 2.414213562373095
_TAN_PI_8 = 0.41421356237309503
_PI_4 = 0.7853981633974483
_PI_2 = 1.5707963267948966
_TWO_OVER_PI = 0.6366197723675814
# π/2 = _PIO2_A + _PIO2_B + _PIO2_C, _PIO2_A with 31 significant bits so that k·_PIO2_A is exact.
_PIO2_A = 1.5707963267341256
_PIO2_B = 6.077100506506192e-11
_PIO2_C = 3.5215598651832e-27
# π = _PI_A + _PI_B + _PI_C (twice the π/2 parts: exact); 1/(2n+1)! for n = 10, 9, .., 1
_ONE_OVER_PI = 0.3183098861837907
_PI_A = 2.0 * _PIO2_A
_PI_B = 2.0 * _PIO2_B
_PI_C = 2.0 * _PIO2_C
_SIN_TAYLOR = (
    1.0 / 51090942171709440000.0,
    1.0 / 121645100408832000.0,
    1.0 / 355687428096000.0,
    1.0 / 1307674368000.0,
    1.0 / 6227020800.0,
    1.0 / 39916800.0,
    1.0 / 362880.0,
    1.0 / 5040.0,
    1.0 / 120.0,
    1.0 / 6.0,
)


@njit(cache=True, inline="always")
def _atan_reduction(x):
    """(t, base) with atan|x| = base + atan t and |t| ≤ tan(π/8): 1/x beyond tan 3π/8,
    (x−1)/(x+1) beyond tan π/8. Selects only, so that lane loops vectorise."""
    t = abs(x)
    big = t > _TAN_3PI_8
    mid = t > _TAN_PI_8
    numerator = -1.0 if big else (t - 1.0 if mid else t)
    denominator = t if big else (t + 1.0 if mid else 1.0)
    base = _PI_2 if big else (_PI_4 if mid else 0.0)
    return numerator / denominator, base


@njit(cache=True, inline="always")
def fast_atan(x):
    """atan(x) for a float x. Branch-free (selects only), so that lane loops vectorise."""
    t, base = _atan_reduction(x)
    z = t * t
    p = _ATAN_POLY[0]
    p = fma(p, z, _ATAN_POLY[1])
    p = fma(p, z, _ATAN_POLY[2])
    p = fma(p, z, _ATAN_POLY[3])
    p = fma(p, z, _ATAN_POLY[4])
    p = fma(p, z, _ATAN_POLY[5])
    p = fma(p, z, _ATAN_POLY[6])
    p = fma(p, z, _ATAN_POLY[7])
    p = fma(p, z, _ATAN_POLY[8])
    p = fma(p, z, _ATAN_POLY[9])
    p = fma(p, z, _ATAN_POLY[10])
    result = base + fma(t * z, p, t)
    return -result if x < 0.0 else result


@njit(cache=True, inline="always")
def _sin_poly(r):
    z = r * r
    p = fma(z, 1.0 / 355687428096000.0, -1.0 / 1307674368000.0)
    p = fma(p, z, 1.0 / 6227020800.0)
    p = fma(p, z, -1.0 / 39916800.0)
    p = fma(p, z, 1.0 / 362880.0)
    p = fma(p, z, -1.0 / 5040.0)
    p = fma(p, z, 1.0 / 120.0)
    p = fma(p, z, -1.0 / 6.0)
    return fma(r * z, p, r)


@njit(cache=True, inline="always")
def _cos_poly(r):
    z = r * r
    q = fma(z, -1.0 / 6402373705728000.0, 1.0 / 20922789888000.0)
    q = fma(q, z, -1.0 / 87178291200.0)
    q = fma(q, z, 1.0 / 479001600.0)
    q = fma(q, z, -1.0 / 3628800.0)
    q = fma(q, z, 1.0 / 40320.0)
    q = fma(q, z, -1.0 / 720.0)
    q = fma(q, z, 1.0 / 24.0)
    q = fma(q, z, -0.5)
    return fma(z, q, 1.0)


@njit(cache=True, inline="always")
def fast_sincos(x):
    """(sin x, cos x) for a float x with |x| < 1e6 (the reduction's absolute error is below
    1e-21 there; relative to the value near the zeros of large x it is coarser, unlike
    :func:`fast_sin`'s). Branch-free."""
    k = np.floor(x * _TWO_OVER_PI + 0.5)
    r = ((x - k * _PIO2_A) - k * _PIO2_B) - k * _PIO2_C
    s, c = _sin_poly(r), _cos_poly(r)
    quadrant = int(k) & 3
    odd = (quadrant & 1) == 1
    sign = -1.0 if quadrant >= 2 else 1.0
    return sign * (c if odd else s), sign * (-s if odd else c)


@njit(cache=True, inline="always")
def fast_sincos_wide(x):
    """:func:`fast_sincos`, the same bits, for the kernel's phased 512-bit lane loops: the
    quadrant through np.int64(), a plain conversion. numba's int() is a call that LLVM's loop
    vectoriser can meet before it is inlined, and it then left such a loop scalar; in the
    one-loop lane stage int() ran ~10% faster at batch 1, so fast_sincos keeps it."""
    k = np.floor(x * _TWO_OVER_PI + 0.5)
    r = ((x - k * _PIO2_A) - k * _PIO2_B) - k * _PIO2_C
    s, c = _sin_poly(r), _cos_poly(r)
    quadrant = np.int64(k) & 3
    odd = (quadrant & 1) == 1
    sign = -1.0 if quadrant >= 2 else 1.0
    return sign * (c if odd else s), sign * (-s if odd else c)


@njit(cache=True, inline="always")
def fast_sin(x):
    """sin x for a float x with |x| < 1e6, one polynomial: x reduced by k·π (a three-part
    Cody-Waite π, its last two parts subtracted in FMAs: within 2 ulps there, near the zeros
    kπ too) to r in [−π/2, π/2], sin x = (−1)^k sin r, with the Taylor series
    of sin r to r²¹ (truncation 1.2e-18 at π/2). Half the work of :func:`fast_sincos`, which
    evaluates both sin and cos on [−π/4, π/4] to select one. Branch-free, no integer
    conversion (the parity of k from k/2), so that lane loops vectorise."""
    k = np.floor(x * _ONE_OVER_PI + 0.5)
    r = fma(-k, _PI_C, fma(-k, _PI_B, x - k * _PI_A))  # k·_PI_B, k·_PI_C not rounded apart
    z = r * r
    p = fma(z, _SIN_TAYLOR[0], -_SIN_TAYLOR[1])
    p = fma(p, z, _SIN_TAYLOR[2])
    p = fma(p, z, -_SIN_TAYLOR[3])
    p = fma(p, z, _SIN_TAYLOR[4])
    p = fma(p, z, -_SIN_TAYLOR[5])
    p = fma(p, z, _SIN_TAYLOR[6])
    p = fma(p, z, -_SIN_TAYLOR[7])
    p = fma(p, z, _SIN_TAYLOR[8])
    p = fma(p, z, -_SIN_TAYLOR[9])
    s = fma(r * z, p, r)
    half = 0.5 * k
    return -s if half != np.floor(half) else s


fast_sin_wide = fast_sin
"""The phased lane loops' sine: fast_sin itself (it has no integer conversion to keep a loop
scalar)."""


@njit(cache=True, inline="always")
def fast_cos(x):
    return fast_sincos(x)[1]


@intrinsic
def fma(typingctx, a, b, c):
    """a·b + c rounded once (LLVM's llvm.fma: the FMA instruction, vectorised in lane loops)."""
    if not all(isinstance(t, types.Float) for t in (a, b, c)):
        return None

    def codegen(context, builder, signature, args):
        f64 = ir.DoubleType()
        args = [
            context.cast(builder, v, t, types.float64)
            for v, t in zip(args, signature.args, strict=True)
        ]
        fn = cgutils.get_or_insert_function(
            builder.module, ir.FunctionType(f64, [f64, f64, f64]), "llvm.fma.f64"
        )
        return builder.call(fn, args)

    return types.float64(a, b, c), codegen


@njit(cache=True, inline="always")
def divide(numerator, denominator, reciprocal):
    """numerator / denominator, correctly rounded (the same bits as the division), from
    ``reciprocal`` = 1.0 / denominator (Markstein's correction: q = x·y, then q + (x − b·q)·y,
    the remainder x − b·q exact with one FMA), for a positive denominator. Two FMAs and a
    product instead of a division, which costs 2 cycles a lane even in 512-bit vectors:
    worth it where the denominator is a constant of many divisions (the kernel's masses and
    inertias). Finite values only: an infinite numerator gives NaN, not ±inf (the kernel
    flags either as diverged)."""
    q = numerator * reciprocal
    # −(x − b·q), so that x = −0 gives −0 (a positive denominator: the sign of zero kept)
    return fma(-fma(q, denominator, -numerator), reciprocal, q)


@njit(cache=True)
def _evaluate(values, which):
    out = np.empty((values.size, 2))
    for i in range(values.size):
        if which == 0:
            out[i, 0] = fast_atan(values[i])
            out[i, 1] = 0.0
        elif which == 1:
            out[i, 0], out[i, 1] = fast_sincos(values[i])
        elif which == 4:
            out[i, 0], out[i, 1] = fast_sincos_wide(values[i])
        elif which == 5:
            out[i, 0] = fast_sin(values[i])
            out[i, 1] = 0.0
        elif which == 2:
            out[i, 0] = approx_atan(values[i])
            out[i, 1] = 0.0
        else:
            out[i, 0], out[i, 1] = approx_sincos(values[i])
    return out


# --- approximate variants (SimParams.fast_rhs): lower degrees, Horner steps as FMAs --------
# A least-squares fit of (atan t − t)/t³ in z = t² on [0, tan(π/8)] of degree 6 (atan within
# 1.2e-12 relative, numpy's double-precision fit), and sin/cos Taylor series to x¹³ and x¹²
# (truncation 2e-14 and 4e-13 at π/4). RK4 at 1 ms is ~1e-6 from the exact trajectory after
# 20 s (benchmarks/accuracy.py): far coarser than what these change.
_ATAN_FAST = (
    -0.038203735598815854,
    0.07007306304912528,
    -0.09000452053173373,
    0.11104401497009242,
    -0.14285445678532194,
    0.19999994887053416,
    -0.3333333330046358,
)


@njit(cache=True, inline="always")
def approx_atan(x):
    """atan(x), relative error ~1e-12 (the reductions of :func:`fast_atan`)."""
    t, base = _atan_reduction(x)
    z = t * t
    p = _ATAN_FAST[0]
    p = fma(p, z, _ATAN_FAST[1])
    p = fma(p, z, _ATAN_FAST[2])
    p = fma(p, z, _ATAN_FAST[3])
    p = fma(p, z, _ATAN_FAST[4])
    p = fma(p, z, _ATAN_FAST[5])
    p = fma(p, z, _ATAN_FAST[6])
    result = base + fma(t * z, p, t)
    return -result if x < 0.0 else result


@njit(cache=True, inline="always")
def approx_sincos(x):
    """(sin x, cos x), absolute error ~5e-13, for |x| < 1e6 (the reduction of fast_sincos)."""
    k = np.floor(x * _TWO_OVER_PI + 0.5)
    r = ((x - k * _PIO2_A) - k * _PIO2_B) - k * _PIO2_C
    z = r * r
    p = fma(z, 1.0 / 6227020800.0, -1.0 / 39916800.0)
    p = fma(p, z, 1.0 / 362880.0)
    p = fma(p, z, -1.0 / 5040.0)
    p = fma(p, z, 1.0 / 120.0)
    p = fma(p, z, -1.0 / 6.0)
    s = fma(r * z, p, r)
    q = fma(z, 1.0 / 479001600.0, -1.0 / 3628800.0)
    q = fma(q, z, 1.0 / 40320.0)
    q = fma(q, z, -1.0 / 720.0)
    q = fma(q, z, 1.0 / 24.0)
    q = fma(q, z, -0.5)
    c = fma(z, q, 1.0)
    quadrant = np.int64(k) & 3
    odd = (quadrant & 1) == 1
    sign = -1.0 if quadrant >= 2 else 1.0
    return sign * (c if odd else s), sign * (-s if odd else c)


@njit(cache=True, inline="always")
def approx_sin(x):
    return approx_sincos(x)[0]


@njit(cache=True, error_model="numpy")
def divide_all(numerators, denominators):
    """:func:`divide` over two 1-D arrays, each reciprocal from a division (tests)."""
    out = np.empty(numerators.size)
    for i in range(numerators.size):
        out[i] = divide(numerators[i], denominators[i], 1.0 / denominators[i])
    return out


_FUNCTIONS = {
    "atan": 0,
    "sincos": 1,
    "approx_atan": 2,
    "approx_sincos": 3,
    "sincos_wide": 4,
    "sin": 5,
}


def evaluate(values: np.ndarray, function: str) -> np.ndarray:
    """Evaluate "atan" or "sin" (→ (n, 2), the value in column 0) or "sincos" (or the
    "approx_" variants of atan and sincos, or "sincos_wide") over a 1-D array (tests)."""
    return _evaluate(np.ascontiguousarray(values, dtype=float), _FUNCTIONS[function])
