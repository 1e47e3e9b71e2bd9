"""
Second-order-section filters stepped one sample at a time in plain floats.

The compensator, the band-pass and the demodulator low-pass are all SOS
cascades in transposed direct form II.  One numpy call per sample costs more
than this arithmetic in Python floats (design.md section 2), and the same
realisation is what :mod:`mems_gyro_core.analysis` puts in its state-space
model, so the analysis describes the filter that runs, not a cousin of it.
"""

from __future__ import annotations

from typing import List, Sequence, Tuple

import numpy as np

from .loop_math import sos_section

Section = Tuple[float, float, float, float, float]  # b0 b1 b2 a1 a2 (a0 = 1)


def sos_from_array(sos: np.ndarray) -> List[Section]:
    out = []
    for row in np.atleast_2d(sos):
        b0, b1, b2, a0, a1, a2 = (float(x) for x in row)
        out.append((b0 / a0, b1 / a0, b2 / a0, a1 / a0, a2 / a0))
    return out


def sos_from_tf(b: Sequence[float], a: Sequence[float]) -> List[Section]:
    """Sections of a transfer function in powers of z^-1 (order <= 2 kept as one section)."""
    b = np.atleast_1d(np.asarray(b, dtype=float))
    a = np.atleast_1d(np.asarray(a, dtype=float))
    n = max(len(a), len(b))
    if n <= 3:
        bb = np.zeros(3)
        aa = np.zeros(3)
        bb[:len(b)] = b
        aa[:len(a)] = a
        return sos_from_array(np.concatenate([bb, aa])[None, :])
    from scipy.signal import tf2sos
    return sos_from_array(tf2sos(b, a))


class SOSFilter:
    """y = H(z) x, stepped per sample."""

    __slots__ = ('sections', 'state', '_pairs')

    def __init__(self, sections: Sequence[Section]):
        # a coefficient may also be a numpy array of shape (M,): an ensemble's
        # per-member coefficients, stepped with the same arithmetic
        self.sections = [tuple(c if isinstance(c, np.ndarray) and c.ndim else float(c)
                               for c in s) for s in sections]
        self.state = [[0.0, 0.0] for _ in self.sections]
        # each section with its state, paired once: step runs every sample of every filter
        self._pairs = tuple(zip(self.sections, self.state))

    def reset(self) -> None:
        for st in self.state:
            st[0] = 0.0
            st[1] = 0.0

    def step(self, x: float) -> float:
        # elementwise arithmetic only: the same code steps an ensemble's (M,) arrays
        for sec, z in self._pairs:
            x, z[0], z[1] = sos_section(sec, z[0], z[1], x)
        return x

    def response(self, z: complex) -> complex:
        h = 1.0 + 0j
        zi = 1.0 / z
        for b0, b1, b2, a1, a2 in self.sections:
            h *= (b0 + b1 * zi + b2 * zi * zi) / (1.0 + a1 * zi + a2 * zi * zi)
        return h

    def state_space(self) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Return (A, B, C, D) of exactly this cascade in TDF-II, states in the order stepped."""
        n = 2 * len(self.sections)
        A = np.zeros((n, n))
        B = np.zeros(n)
        C = np.zeros(n)
        D = 1.0
        # input of section i is  Cin_i . x + Din_i u
        cin = np.zeros(n)
        din = 1.0
        for i, (b0, b1, b2, a1, a2) in enumerate(self.sections):
            j = 2 * i
            # section output y = z1 + b0 * in
            cy = cin * b0
            cy[j] += 1.0
            dy = din * b0
            # z1' = b1 in - a1 y + z2 ;  z2' = b2 in - a2 y
            A[j] += b1 * cin - a1 * cy
            A[j, j + 1] += 1.0
            B[j] = b1 * din - a1 * dy
            A[j + 1] += b2 * cin - a2 * cy
            B[j + 1] = b2 * din - a2 * dy
            cin, din = cy, dy
        C[:] = cin
        D = din
        return A, B, C, D
