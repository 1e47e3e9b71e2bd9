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
The loop's blocks as step objects: what each node runs, one sample at a time.

Each ROS node wraps exactly one of these and calls it unchanged; the
reference engine (:mod:`mems_gyro_core.engine`) wires the same objects in one
process.  Their boundaries are SI floats (what the messages carry), their
insides nondimensional, the drive phase a table lookup by ``k % N``.  The
arithmetic itself is :mod:`mems_gyro_core.loop_math`'s, which the compiled
kernel inlines too; a step object holds coefficients and state, checks the
protocol, and calls those functions.  ``coefficients()`` gives the kernel
(and anyone else) the numbers it runs with.

Sample k covers [t_k, t_k+1): the plant's measurement of sample k is taken at
t_k, the force computed from it is held over the sample (zero-order hold, no
extra delay), and the add-on's compensation computed from u_C up to the end
of block b is applied from sample (b + 1 + staleness) * block_samples.

The arithmetic is elementwise, so the same methods also run a Monte Carlo
ensemble (:mod:`mems_gyro_core.ensemble`): there each per-member float is a
numpy array of shape (M,), the finiteness checks go through ``self._finite``
(``math.isfinite`` here, an all-members check in an ensemble) and the noise
comes from an :class:`EnsembleNoiseSource`.  numpy does IEEE double
arithmetic elementwise exactly like Python floats, so each member equals a
single run of its own configuration bit for bit.

Each step object has a module of its own (:mod:`~mems_gyro_core.sense_plant`,
:mod:`~mems_gyro_core.force_balance`, :mod:`~mems_gyro_core.adaptive_addon`,
:mod:`~mems_gyro_core.demodulator`, :mod:`~mems_gyro_core.rate_hold`), beside
the noise they draw (:mod:`~mems_gyro_core.noise_source`) and the tuples they
hand on (:mod:`~mems_gyro_core.block_types`); this module gathers them under
the one name the nodes, the engines and the tests import.
"""

from __future__ import annotations

import numpy as np

from .adaptive_addon import AdaptiveAddon  # noqa: F401 - re-exported, as below
from .block_types import (AddonCoefficients, Compensation, ControllerCoefficients,  # noqa: F401
                          DemodulatorCoefficients, DeviceCoefficients, PlantCoefficients)
from .demodulator import ConventionalDemodulator, OutputDecimator, PairDecimator  # noqa: F401
from .force_balance import ForceBalanceController  # noqa: F401
from .loop_errors import InputError, ProtocolError  # noqa: F401
from .noise_source import (EnsembleNoiseSource, NOISE_CHUNK_SAMPLES,  # noqa: F401
                           NoiseSource, NORMALS_PER_SAMPLE)
from .rate_hold import RateHold  # noqa: F401
from .sense_plant import device_coefficients, SensePlant  # noqa: F401


def all_finite(x) -> bool:
    """``math.isfinite`` for a scalar or for every member of an ensemble array."""
    return bool(np.isfinite(x).all())
