"""Python's ``repr`` of floats, compiled (numba; imported only by :mod:`parc.recognition.float_text`).

The shortest decimal that reads back to the same double, the closest such when several are as short — the digits
``float.__repr__`` writes (David Gay's ``dtoa`` mode 0) — found with Ryu (Ulf Adams, "Ryū: fast float-to-string
conversion", PLDI 2018, the ``d2s`` algorithm of its reference implementation: the 128-bit multiplications as
64-bit halves), then written in ``repr``'s layout: positional from 1e-4 up to 1e16, else ``d.ddde+XX``.
:func:`parc.recognition.float_text.reprs` checks it against ``repr`` before it is used. Module-level functions,
so that numba caches their machine code on disk (``cache=True``).
"""

from __future__ import annotations

from typing import Any

import numba  # type: ignore[import-untyped,import-not-found,unused-ignore]
import numpy as np

njit = numba.njit(cache=True, nogil=True)
njit_inline = numba.njit(cache=True, nogil=True, inline="always")
_u64 = numba.uint64
B = 125  # the bits kept of 5**i and of its inverse (Ryu's DOUBLE_POW5_BITCOUNT, DOUBLE_POW5_INV_BITCOUNT)


def _tables() -> tuple[Any, Any]:
    """Ryu's tables, exact from Python's integers: ``2**j // 5**i + 1`` (the inverses, i < 342) and the top 125 bits
    of ``5**i`` (i < 326), as (low, high) 64-bit words."""
    m64 = (1 << 64) - 1
    inv = np.zeros((342, 2), dtype=np.uint64)
    pow5 = np.zeros((326, 2), dtype=np.uint64)
    for i in range(342):
        p = 5**i
        v = (1 << (p.bit_length() - 1 + B)) // p + 1
        inv[i, 0], inv[i, 1] = v & m64, v >> 64
    for i in range(326):
        p = 5**i
        j = p.bit_length() - B
        v = p >> j if j >= 0 else p << -j
        pow5[i, 0], pow5[i, 1] = v & m64, v >> 64
    return inv, pow5


_INV, _POW = _tables()


@njit_inline  # type: ignore[misc]
def _umul128(a: Any, b: Any) -> tuple[Any, Any]:
    m32 = _u64(0xFFFFFFFF)
    a0, a1 = a & m32, a >> _u64(32)
    b0, b1 = b & m32, b >> _u64(32)
    p00 = a0 * b0
    p01 = a0 * b1
    p10 = a1 * b0
    p11 = a1 * b1
    mid = (p00 >> _u64(32)) + (p01 & m32) + (p10 & m32)
    lo = (mid << _u64(32)) | (p00 & m32)
    hi = p11 + (p01 >> _u64(32)) + (p10 >> _u64(32)) + (mid >> _u64(32))
    return hi, lo

@njit_inline  # type: ignore[misc]
def _mulshift(m: Any, lo_mul: Any, hi_mul: Any, j: int) -> Any:
    # ((m * (hi_mul << 64 | lo_mul)) >> j), j >= 64
    b0hi, _ = _umul128(m, lo_mul)
    b2hi, b2lo = _umul128(m, hi_mul)
    lo = b2lo + b0hi
    hi = b2hi + _u64(1 if lo < b2lo else 0)
    s = j - 64
    if s == 0:
        return lo
    return (hi << _u64(64 - s)) | (lo >> _u64(s))

@njit  # type: ignore[misc]
def _pow5_factor(v: Any) -> int:
    c = 0
    while True:
        q = v // _u64(5)
        if v - q * _u64(5) != 0:
            return c
        v = q
        c += 1

@njit  # type: ignore[misc]
def _d2d(m2_in: Any, e_in: Any) -> tuple[Any, int]:
    """(digits, exponent) of the shortest: value = digits * 10**exponent."""
    if e_in == 0:
        e2 = 1 - 1023 - 52 - 2
        m2 = m2_in
    else:
        e2 = e_in - 1023 - 52 - 2
        m2 = (_u64(1) << _u64(52)) | m2_in
    even = (m2 & _u64(1)) == 0
    accept = even
    mv = _u64(4) * m2
    mmshift = _u64(1) if (m2_in != 0 or e_in <= 1) else _u64(0)
    vm_tz = False
    vr_tz = False
    if e2 >= 0:
        q = ((e2 * 78913) >> 18) - (1 if e2 > 3 else 0)
        e10 = q
        k = B + (((q * 1217359) >> 19) + 1) - 1
        i = -e2 + q + k
        lo, hi = _INV[q, 0], _INV[q, 1]
        vr = _mulshift(mv, lo, hi, i)
        vp = _mulshift(mv + _u64(2), lo, hi, i)
        vm = _mulshift(mv - _u64(1) - mmshift, lo, hi, i)
        if q <= 21:
            if mv % _u64(5) == 0:
                vr_tz = _pow5_factor(mv) >= q
            elif accept:
                vm_tz = _pow5_factor(mv - _u64(1) - mmshift) >= q
            else:
                vp -= _u64(1 if _pow5_factor(mv + _u64(2)) >= q else 0)
    else:
        q = (((-e2) * 732923) >> 20) - (1 if -e2 > 1 else 0)
        e10 = q + e2
        i = -e2 - q
        k = (((i * 1217359) >> 19) + 1) - B
        j = q - k
        lo, hi = _POW[i, 0], _POW[i, 1]
        vr = _mulshift(mv, lo, hi, j)
        vp = _mulshift(mv + _u64(2), lo, hi, j)
        vm = _mulshift(mv - _u64(1) - mmshift, lo, hi, j)
        if q <= 1:
            vr_tz = True
            if accept:
                vm_tz = mmshift == 1
            else:
                vp -= _u64(1)
        elif q < 63:
            vr_tz = (mv & ((_u64(1) << _u64(q)) - _u64(1))) == 0
    removed = 0
    last = _u64(0)
    ten = _u64(10)
    if vm_tz or vr_tz:
        while vp // ten > vm // ten:
            vm_tz = vm_tz and (vm % ten == 0)
            vr_tz = vr_tz and (last == 0)
            last = vr % ten
            vr //= ten
            vp //= ten
            vm //= ten
            removed += 1
        if vm_tz:
            while vm % ten == 0:
                vr_tz = vr_tz and (last == 0)
                last = vr % ten
                vr //= ten
                vp //= ten
                vm //= ten
                removed += 1
        if vr_tz and last == 5 and vr % _u64(2) == 0:
            last = _u64(4)
        up = (vr == vm and (not accept or not vm_tz)) or last >= 5
        out = vr + _u64(1 if up else 0)
    else:
        up_digit = False
        while vp // ten > vm // ten:
            up_digit = vr % ten >= 5
            vr //= ten
            vp //= ten
            vm //= ten
            removed += 1
        out = vr + _u64(1 if (vr == vm or up_digit) else 0)
    return out, e10 + removed


@njit  # type: ignore[misc]
def format_block(x: Any, buf: Any) -> int:
    """Python's ``repr`` of each finite ``x[i]`` written into ``buf`` (ASCII), each followed by a NUL byte; returns
    the length written (``buf`` holds at least 26 bytes per number)."""
    pos = 0
    dig = np.zeros(20, dtype=np.uint8)
    xb = x.view(np.uint64)
    for n in range(x.shape[0]):
        bits = xb[n]
        neg = (bits >> _u64(63)) != 0
        e_in = np.int64((bits >> _u64(52)) & _u64(0x7FF))
        m_in = bits & _u64((1 << 52) - 1)
        if neg:
            buf[pos] = 45
            pos += 1
        if e_in == 0 and m_in == 0:
            buf[pos] = 48
            buf[pos + 1] = 46
            buf[pos + 2] = 48
            pos += 3
            buf[pos] = 0
            pos += 1
            continue
        d, e = _d2d(m_in, e_in)
        nd = 0
        while d > 0:
            dig[nd] = np.uint8(d % _u64(10))
            d //= _u64(10)
            nd += 1
        # digits are dig[nd-1] .. dig[0]; value = 0.d1d2.. * 10**decpt
        decpt = e + nd
        if decpt <= -4 or decpt > 16:
            buf[pos] = 48 + dig[nd - 1]
            pos += 1
            if nd > 1:
                buf[pos] = 46
                pos += 1
                for t in range(nd - 2, -1, -1):
                    buf[pos] = 48 + dig[t]
                    pos += 1
            buf[pos] = 101
            pos += 1
            ex = decpt - 1
            if ex < 0:
                buf[pos] = 45
                ex = -ex
            else:
                buf[pos] = 43
            pos += 1
            if ex >= 100:
                buf[pos] = 48 + ex // 100
                pos += 1
                ex %= 100
                buf[pos] = 48 + ex // 10
                buf[pos + 1] = 48 + ex % 10
                pos += 2
            else:
                buf[pos] = 48 + ex // 10
                buf[pos + 1] = 48 + ex % 10
                pos += 2
        elif decpt <= 0:
            buf[pos] = 48
            buf[pos + 1] = 46
            pos += 2
            for _t in range(-decpt):
                buf[pos] = 48
                pos += 1
            for t in range(nd - 1, -1, -1):
                buf[pos] = 48 + dig[t]
                pos += 1
        elif decpt >= nd:
            for t in range(nd - 1, -1, -1):
                buf[pos] = 48 + dig[t]
                pos += 1
            for _t in range(decpt - nd):
                buf[pos] = 48
                pos += 1
            buf[pos] = 46
            buf[pos + 1] = 48
            pos += 2
        else:
            for t in range(nd - 1, nd - 1 - decpt, -1):
                buf[pos] = 48 + dig[t]
                pos += 1
            buf[pos] = 46
            pos += 1
            for t in range(nd - 1 - decpt, -1, -1):
                buf[pos] = 48 + dig[t]
                pos += 1
        buf[pos] = 0
        pos += 1
    return pos

