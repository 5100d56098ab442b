"""The fast path of the SINUMERIK parser: one jitted pass over a run of ``rec`` rows.

A trace's bulk is its ``<rec time=".." f1=".." .../>`` rows; asking expat for them costs a
Python call and a dozen string objects per row. Inside a dataFrame
:mod:`backend.ingest.sinumerik_xml` instead hands runs of raw bytes to :func:`scan_recs`,
which reads the rows of the plain form SINUMERIK writes and converts their numbers, while
expat still reads every byte (with no callbacks) so well-formedness is checked as before.

The kernel reads only what it is sure of and stops at the first thing it is not: any
other markup (``</dataFrame>``, a comment, another element), an attribute value with an
entity reference, ``<`` or a non-ASCII byte, an attribute that names no declared signal,
a row without a time, or a number outside the decimal grammar below. The caller then
lets expat's callbacks take over from there, so those rows get the parser's full
handling and its error messages.

Numbers: ``[+-]? (d+ [.d*] | .d+) ([eE] [+-]? d+)?``. With at most 15 significant digits
and a decimal exponent within +-22, ``m * 10**e`` (or ``m / 10**-e``) is one IEEE
operation on exact operands, hence correctly rounded (Clinger's fast path, W. D. Clinger,
"How to read floating point numbers accurately", PLDI 1990) — the value ``float()``
gives. Other numbers of that grammar are flagged and converted by ``float()`` itself.
"""

from __future__ import annotations

import numpy as np
from numba import njit

NEED_MORE = 0
"""The bytes end inside a row: call again with the rest from ``consumed`` on."""
STOP = 1
"""Something the fast path does not read starts at ``consumed``: expat's callbacks take it."""

_LT, _GT, _SLASH, _EQ = 60, 62, 47, 61
_DQ, _SQ, _AMP = 34, 39, 38
_PLUS, _MINUS, _DOT = 43, 45, 46
_MAX_FAST = 2**53  # mantissas up to this are exact doubles
POW10 = np.array([10.0**k for k in range(23)])  # exact doubles (10**22 < 2**53 * 2**22)


@njit(cache=True, inline="always")
def _is_space(c: int) -> bool:
    return c == 32 or c == 9 or c == 10 or c == 13


@njit(cache=True, inline="always")
def _is_name(c: int) -> bool:
    return (97 <= c <= 122) or (65 <= c <= 90) or (48 <= c <= 57) or c == 95 or c == 45 or c == 46


@njit(cache=True)
def _decimal(buf: np.ndarray, s: int, e: int, pow10: np.ndarray) -> tuple[float, int]:
    """Value of ``buf[s:e]`` and 1 (exact), 0 (valid, convert with float()), -1 (not
    of the grammar)."""
    i = s
    neg = False
    if i < e and (buf[i] == _PLUS or buf[i] == _MINUS):
        neg = buf[i] == _MINUS
        i += 1
    m = 0
    n_sig = 0
    n_digits = 0
    frac = 0
    while i < e and 48 <= buf[i] <= 57:
        d = buf[i] - 48
        if n_sig > 0 or d != 0:
            n_sig += 1
            if n_sig <= 18:
                m = m * 10 + d
        n_digits += 1
        i += 1
    if i < e and buf[i] == _DOT:
        i += 1
        while i < e and 48 <= buf[i] <= 57:
            d = buf[i] - 48
            if n_sig > 0 or d != 0:
                n_sig += 1
                if n_sig <= 18:
                    m = m * 10 + d
            n_digits += 1
            frac += 1
            i += 1
    if n_digits == 0:
        return 0.0, -1
    exp = 0
    if i < e and (buf[i] == 101 or buf[i] == 69):  # e E
        i += 1
        exp_neg = False
        if i < e and (buf[i] == _PLUS or buf[i] == _MINUS):
            exp_neg = buf[i] == _MINUS
            i += 1
        n_exp = 0
        while i < e and 48 <= buf[i] <= 57:
            if n_exp < 6:
                exp = exp * 10 + (buf[i] - 48)
            n_exp += 1
            i += 1
        if n_exp == 0:
            return 0.0, -1
        if n_exp >= 6:
            return 0.0, 0
        if exp_neg:
            exp = -exp
    if i != e:
        return 0.0, -1
    if n_sig > 15 or m > _MAX_FAST:
        return 0.0, 0
    k = exp - frac
    x = float(m)
    if m == 0:
        k = 0
    if k > 22 or k < -22:
        return 0.0, 0
    x = x * pow10[k] if k >= 0 else x / pow10[-k]
    return (-x if neg else x), 1


@njit(cache=True)
def _key(buf: np.ndarray, s: int, e: int, keys: np.ndarray, key_off: np.ndarray) -> int:
    """Index of the name ``buf[s:e]`` in the packed key list, -1 if absent."""
    n = e - s
    for k in range(key_off.size - 1):
        a, b = key_off[k], key_off[k + 1]
        if b - a != n:
            continue
        same = True
        for j in range(n):
            if buf[s + j] != keys[a + j]:
                same = False
                break
        if same:
            return k
    return -1


@njit(cache=True)
def scan_recs(
    buf: np.ndarray,
    keys: np.ndarray,
    key_off: np.ndarray,
    skip_first: bool,
    out_rec: np.ndarray,
    out_key: np.ndarray,
    out_val: np.ndarray,
    out_slow: np.ndarray,
    pow10: np.ndarray,
) -> tuple[int, int, int, int, int, int]:
    """Read the rec rows at the start of ``buf`` (uint8).

    ``keys``/``key_off`` pack the attribute names (key 0 is ``time``, key k the frame's
    k-th signal id). Each value read goes to ``out_rec`` (row number from 0), ``out_key``,
    ``out_val``; values that ``float()`` must convert go to ``out_slow`` as triples
    (value index, start, end of its bytes). Outputs must hold ``buf.size // 4 + 1``
    entries (``out_slow`` three times that): a value takes at least 4 bytes (``a=""``).
    With ``skip_first`` the first row is read but not counted (the caller has it).

    Returns (status, consumed, rows, values, slow values, first row skipped).
    """
    end = buf.size
    i = 0
    n_rec = 0
    n_val = 0
    n_slow = 0
    skipped = 0
    while True:
        while i < end and buf[i] != _LT:  # text between rows: expat checks it
            i += 1
        row = i
        if end - i < 5:
            # "<rec" and one more byte decide; fewer: decide now if they already differ
            tag = (_LT, 114, 101, 99)
            for j in range(end - i):
                if buf[i + j] != tag[j]:
                    return STOP, row, n_rec, n_val, n_slow, skipped
            return NEED_MORE, row, n_rec, n_val, n_slow, skipped
        c4 = buf[i + 4]
        if not (
            buf[i + 1] == 114
            and buf[i + 2] == 101
            and buf[i + 3] == 99
            and (_is_space(c4) or c4 in (_SLASH, _GT))
        ):
            return STOP, row, n_rec, n_val, n_slow, skipped
        i += 4
        v0, s0 = n_val, n_slow
        has_time = False
        closed = False
        while True:
            while i < end and _is_space(buf[i]):
                i += 1
            if i >= end:
                return NEED_MORE, row, n_rec, v0, s0, skipped
            c = buf[i]
            if c == _SLASH:
                if i + 1 >= end:
                    return NEED_MORE, row, n_rec, v0, s0, skipped
                if buf[i + 1] != _GT:
                    return STOP, row, n_rec, v0, s0, skipped
                i += 2
                closed = True
                break
            if c == _GT:
                i += 1
                break
            ns = i
            while i < end and _is_name(buf[i]):
                i += 1
            if i >= end:
                return NEED_MORE, row, n_rec, v0, s0, skipped
            ne = i
            if ne == ns:
                return STOP, row, n_rec, v0, s0, skipped
            while i < end and _is_space(buf[i]):
                i += 1
            if i >= end:
                return NEED_MORE, row, n_rec, v0, s0, skipped
            if buf[i] != _EQ:
                return STOP, row, n_rec, v0, s0, skipped
            i += 1
            while i < end and _is_space(buf[i]):
                i += 1
            if i >= end:
                return NEED_MORE, row, n_rec, v0, s0, skipped
            q = buf[i]
            if q != _DQ and q != _SQ:
                return STOP, row, n_rec, v0, s0, skipped
            i += 1
            vs = i
            while i < end and buf[i] != q:
                b = buf[i]
                if b in (_AMP, _LT) or b >= 128:
                    return STOP, row, n_rec, v0, s0, skipped
                i += 1
            if i >= end:
                return NEED_MORE, row, n_rec, v0, s0, skipped
            ve = i
            i += 1
            k = _key(buf, ns, ne, keys, key_off)
            if k < 0:
                return STOP, row, n_rec, v0, s0, skipped
            if k == 0:
                if has_time:  # twice: expat refuses the row, the callbacks say so
                    return STOP, row, n_rec, v0, s0, skipped
                has_time = True
            x, exact = _decimal(buf, vs, ve, pow10)
            if exact < 0:
                return STOP, row, n_rec, v0, s0, skipped
            if exact == 0:
                out_slow[3 * n_slow] = n_val
                out_slow[3 * n_slow + 1] = vs
                out_slow[3 * n_slow + 2] = ve
                n_slow += 1
            out_rec[n_val] = n_rec
            out_key[n_val] = k
            out_val[n_val] = x
            n_val += 1
        if not has_time:
            return STOP, row, n_rec, v0, s0, skipped
        if not closed:
            # <rec ...></rec>: only white space may stand between; anything else is
            # expat's to read, after this row (whose start tag is complete) is counted.
            while i < end and _is_space(buf[i]):
                i += 1
            if end - i < 6:
                tail = (_LT, _SLASH, 114, 101, 99)
                for j in range(min(end - i, 5)):
                    if buf[i + j] != tail[j]:
                        return _count(i, n_rec, n_val, n_slow, skip_first, skipped, v0, s0)
                return NEED_MORE, row, n_rec, v0, s0, skipped
            if not (
                buf[i] == _LT
                and buf[i + 1] == _SLASH
                and buf[i + 2] == 114
                and buf[i + 3] == 101
                and buf[i + 4] == 99
                and (_is_space(buf[i + 5]) or buf[i + 5] == _GT)
            ):
                return _count(i, n_rec, n_val, n_slow, skip_first, skipped, v0, s0)
            i += 5
            while i < end and _is_space(buf[i]):
                i += 1
            if i >= end:
                return NEED_MORE, row, n_rec, v0, s0, skipped
            if buf[i] != _GT:
                return STOP, row, n_rec, v0, s0, skipped
            i += 1
        if skip_first and not skipped:
            skipped = 1
            n_val, n_slow = v0, s0
        else:
            n_rec += 1


@njit(cache=True, inline="always")
def _count(
    at: int, n_rec: int, n_val: int, n_slow: int, skip_first: bool, skipped: int, v0: int, s0: int
) -> tuple[int, int, int, int, int, int]:
    """STOP after a row whose start tag is read: count it (or skip it) and stop at ``at``."""
    if skip_first and not skipped:
        return STOP, at, n_rec, v0, s0, 1
    return STOP, at, n_rec + 1, n_val, n_slow, skipped


def warm_up() -> None:
    """Compile (or load the cache of) :func:`scan_recs`."""
    buf = np.frombuffer(b'<rec time="0.5" f1="1e-3"/><rec time="1" f1="0.25"></rec>', np.uint8)
    keys = np.frombuffer(b"timef1", np.uint8)
    key_off = np.array([0, 4, 6], dtype=np.int64)
    n = buf.size // 4 + 1
    scan_recs(
        buf,
        keys,
        key_off,
        False,
        np.empty(n, np.int32),
        np.empty(n, np.int32),
        np.empty(n, np.float64),
        np.empty(3 * n, np.int32),
        POW10,
    )
