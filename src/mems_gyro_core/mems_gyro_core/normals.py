# Copyright 2026 The mems_gyro Authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
numpy's PCG64 and its standard-normal ziggurat, compiled, for many generators at once.

The plain step objects draw their noise from
``numpy.random.Generator(PCG64(seed)).standard_normal``.  The compiled
kernel must draw the very same numbers, for M members, inside its nogil
loop: numba's own ``Generator`` calls numpy's bit generator through a
function pointer, one generator object per call, which neither vectorises
nor lets M generators live in one array.  So this module keeps each
member's PCG64 state in a uint64 array (four words: state high and low,
increment high and low, read off numpy's generator) and steps it with
128-bit arithmetic in LLVM, then applies the same 256-layer ziggurat as
numpy's ``random_standard_normal`` (numpy/random/src/distributions/
distributions.c, the constants numba ships for its own port).  The tail
and wedge branches call ``log1p`` and ``exp`` like numpy's C code;
``test_normals.py`` holds the stream equal to numpy's for many seeds and
millions of draws, tails included.
"""

from __future__ import annotations

from typing import Sequence

from llvmlite import ir
import numpy as np

from .jit import intrinsic, jit_inline, types

try:
    from numba.np.random._constants import (fi_double, ki_double, wi_double, ziggurat_nor_inv_r,
                                            ziggurat_nor_r)
except ImportError:  # pragma: no cover - numba is pinned; without it nothing here is compiled
    fi_double = ki_double = wi_double = np.zeros(256)
    ziggurat_nor_inv_r = ziggurat_nor_r = 0.0

# PCG_DEFAULT_MULTIPLIER_128 of numpy's pcg64.h
_MULT_HI = 2549297995355413924
_MULT_LO = 4865540595714422341
_MASK64 = (1 << 64) - 1
WORDS = 4  # state hi, state lo, inc hi, inc lo

_WI = np.asarray(wi_double, dtype=np.float64)
_KI = np.asarray(ki_double, dtype=np.uint64)
_FI = np.asarray(fi_double, dtype=np.float64)
_TAIL_R = float(ziggurat_nor_r)
_TAIL_INV_R = float(ziggurat_nor_inv_r)


def pcg64_words(seed: int) -> np.ndarray:
    """Return the four state words of ``numpy.random.PCG64(seed)`` before its first draw."""
    st = np.random.PCG64(seed).state['state']
    s, inc = int(st['state']), int(st['inc'])
    return np.array([s >> 64, s & _MASK64, inc >> 64, inc & _MASK64], dtype=np.uint64)


def pcg64_states(seeds: Sequence[int]) -> np.ndarray:
    """(4, M) state words, one column per seed (lane-contiguous, as the kernel reads them)."""
    return np.ascontiguousarray(np.stack([pcg64_words(s) for s in seeds], axis=1))


@intrinsic
def _pcg64_step(typingctx, s_hi, s_lo, i_hi, i_lo):
    """(state', output): state' = state * MULT + inc (mod 2^128), output = XSL-RR(state')."""
    sig = types.UniTuple(types.uint64, 3)(types.uint64, types.uint64, types.uint64,
                                          types.uint64)

    def codegen(context, builder, signature, args):
        i64 = ir.IntType(64)
        i128 = ir.IntType(128)
        sh, sl, ih, il = args

        def wide(hi, lo):
            return builder.or_(builder.shl(builder.zext(hi, i128), ir.Constant(i128, 64)),
                               builder.zext(lo, i128))
        mult = ir.Constant(i128, (_MULT_HI << 64) | _MULT_LO)
        new = builder.add(builder.mul(wide(sh, sl), mult), wide(ih, il))
        hi = builder.trunc(builder.lshr(new, ir.Constant(i128, 64)), i64)
        lo = builder.trunc(new, i64)
        x = builder.xor(hi, lo)
        rot = builder.lshr(hi, ir.Constant(i64, 58))
        left = builder.and_(builder.sub(ir.Constant(i64, 0), rot), ir.Constant(i64, 63))
        out = builder.or_(builder.lshr(x, rot), builder.shl(x, left))
        return context.make_tuple(builder, signature.return_type, (hi, lo, out))
    return sig, codegen


@jit_inline
def _next_double(s_hi, s_lo, i_hi, i_lo):
    s_hi, s_lo, r = _pcg64_step(s_hi, s_lo, i_hi, i_lo)
    return s_hi, s_lo, np.float64(r >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@jit_inline
def standard_normal(s_hi, s_lo, i_hi, i_lo):
    """
    (state high, state low, x): one N(0, 1) draw of a PCG64 state (numpy's ziggurat).

    The state stays in registers across draws: the kernel loads a lane's
    four words, draws what one sample needs, and stores the two that change.
    """
    while True:
        s_hi, s_lo, r = _pcg64_step(s_hi, s_lo, i_hi, i_lo)
        idx = r & np.uint64(0xff)
        r = r >> np.uint64(8)
        sign = r & np.uint64(1)
        rabs = (r >> np.uint64(1)) & np.uint64(0x000fffffffffffff)
        # the sign as a factor of +-1 (exact: the same bits as ``-x``), not a branch: a
        # coin-flip branch mispredicts every other draw, and each miss also throws away the
        # loop's own work in flight beside the draw
        x = np.float64(rabs) * _WI[idx] * (1.0 - 2.0 * np.float64(sign))
        if rabs < _KI[idx]:
            return s_hi, s_lo, x
        if idx == np.uint64(0):
            while True:
                s_hi, s_lo, d = _next_double(s_hi, s_lo, i_hi, i_lo)
                xx = -_TAIL_INV_R * np.log1p(-d)
                s_hi, s_lo, d = _next_double(s_hi, s_lo, i_hi, i_lo)
                yy = -np.log1p(-d)
                if yy + yy > xx * xx:
                    break
            if (rabs >> np.uint64(8)) & np.uint64(1):
                return s_hi, s_lo, -(_TAIL_R + xx)
            return s_hi, s_lo, _TAIL_R + xx
        s_hi, s_lo, d = _next_double(s_hi, s_lo, i_hi, i_lo)
        if (_FI[idx - np.uint64(1)] - _FI[idx]) * d + _FI[idx] < np.exp(-0.5 * x * x):
            return s_hi, s_lo, x
