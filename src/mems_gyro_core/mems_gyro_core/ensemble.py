"""
Monte Carlo ensemble: M gyros with their own imperfections and noise seeds, stepped together.

Each member is an ordinary configuration (``cfg.with_values({...})``: mode
mismatch, k_xy, Q, d_xy, noise seed, gains, ...), designed by
:func:`mems_gyro_core.design.build_design` like a single gyro.  The members'
step objects (:class:`SensePlant`, :class:`ForceBalanceController`,
:class:`AdaptiveAddon`, with their :class:`SOSFilter` and
:class:`OutputDecimator` insides) are then *stacked*: one object of the same
class whose every per-member float is a numpy array of shape (M,) (a float
all members share stays a float), whose tables are tuples of such arrays,
and whose noise source is an :class:`EnsembleNoiseSource` of the members'
own generators.  The stacked objects run the unchanged step code on the
engine's schedule (:func:`mems_gyro_core.engine.run_loop`).  That code is
elementwise ``+ - *``, which numpy computes in IEEE double exactly as Python
does on floats, so member i's streams equal ``engine.run(cfgs[i])`` bit for
bit (``test_ensemble.py``).

``run(cfgs, fast=True)`` runs the compiled kernel of
:mod:`mems_gyro_core.fast_engine` instead (the same arithmetic, held equal to
this plain path by a test), which is what reaches tens of millions of
gyro-samples per second; ``fast=False`` is the plain, specification path.

The members share what fixes the schedule: the sample rate (mass, drive
stiffness, length scale, samples per cycle), the scenario (one true rate for
all), the duration, the output rate, noise on/off, the add-on on/off with its
block and staleness, and the number of filter sections.
"""

from __future__ import annotations

import math
from typing import Any, List, Optional, Sequence

import numpy as np

from . import fast_engine
from .blocks import (AdaptiveAddon, all_finite, EnsembleNoiseSource, ForceBalanceController,
                     NoiseSource, SensePlant)
from .design import LoopDesign
from .engine import run_loop
from .members import build_designs, check_members, monte_carlo_configs  # noqa: F401 (re-exported)
from .params import ConfigError, GyroConfig
from .perturbation import pad_coefficients
from .results import EnsembleResult, Stream

#: where the stacked step objects are defined: the modules behind ``blocks``, and ``filters``
_STACKED_MODULES = tuple(f'mems_gyro_core.{m}' for m in (
    'adaptive_addon', 'block_types', 'blocks', 'demodulator', 'filters', 'force_balance',
    'noise_source', 'rate_hold', 'sense_plant'))


# ---------------------------------------------------------------------------
# stacking step objects
# ---------------------------------------------------------------------------
def _float_bits_equal(values: Sequence[float]) -> bool:
    a = np.asarray(values, dtype=np.float64)
    return bool((a.view(np.uint64) == a.view(np.uint64)[0]).all())


def stack(values: Sequence[Any], where: str = 'object') -> Any:
    """
    One value that stands for the M members' ``values`` in the step code.

    floats: the float if all members' are bit-identical, else an (M,) array;
    tuples and lists: elementwise; block objects: attribute by attribute;
    ``math.isfinite``: :func:`all_finite`; noise sources: an
    :class:`EnsembleNoiseSource`; anything else must be equal in every member.
    """
    v0 = values[0]
    if v0 is None or isinstance(v0, (bool, int, str)):
        if any(v != v0 or type(v) is not type(v0) for v in values):
            raise ConfigError(f'ensemble members differ in {where} ({v0!r} vs others): '
                              'they must share the loop schedule')
        return v0
    if isinstance(v0, float):
        if not all(isinstance(v, float) for v in values):
            raise ConfigError(f'ensemble members differ in the type of {where}')
        return v0 if _float_bits_equal(values) else np.array(values, dtype=np.float64)
    if isinstance(v0, (tuple, list)):
        if any(type(v) is not type(v0) or len(v) != len(v0) for v in values):
            raise ConfigError(f'ensemble members differ in the length of {where} (filter orders '
                              'and samples per cycle must be equal)')
        items = [stack([v[i] for v in values], f'{where}[{i}]') for i in range(len(v0))]
        if hasattr(v0, '_fields'):       # a NamedTuple of coefficients
            return type(v0)(*items)
        return type(v0)(items)
    if v0 is math.isfinite:
        return all_finite
    if isinstance(v0, NoiseSource):
        return EnsembleNoiseSource(values)
    if isinstance(v0, LoopDesign):
        return tuple(values)          # not used per sample
    cls = type(v0)
    if cls.__module__ in _STACKED_MODULES and not _is_frozen_dataclass(cls):
        if any(type(v) is not cls for v in values):
            raise ConfigError(f'ensemble members differ in the kind of {where}')
        obj = object.__new__(cls)
        for name in _attribute_names(v0):
            setattr(obj, name, stack([getattr(v, name) for v in values], f'{where}.{name}'))
        return obj
    if any(v != v0 for v in values):
        raise ConfigError(f'ensemble members differ in {where} ({v0!r}): they must share mass, '
                          'drive stiffness and length scale (one sample rate)')
    return v0


def _is_frozen_dataclass(cls) -> bool:
    params = getattr(cls, '__dataclass_params__', None)
    return bool(params and params.frozen)


def _attribute_names(obj) -> List[str]:
    names = []
    for klass in type(obj).__mro__:
        names.extend(s for s in getattr(klass, '__slots__', ()) if s not in names)
    names.extend(n for n in getattr(obj, '__dict__', {}) if n not in names)
    return [n for n in names if hasattr(obj, n)]


# ---------------------------------------------------------------------------
# running
# ---------------------------------------------------------------------------
def stacked_blocks(designs: Sequence[LoopDesign]):
    """(plant, controller, add-on or None): the members' step objects stacked into one each."""
    plants = [SensePlant(d) for d in designs]
    _share_polynomial_degrees(plants)
    ctrls = [ForceBalanceController(d) for d in designs]
    plant = stack(plants, 'plant')
    ctrl = stack(ctrls, 'controller')
    addon = None
    if designs[0].cfg.addon.enabled:
        addon = stack([AdaptiveAddon(d) for d in designs], 'add-on')
    return plant, ctrl, addon


def _share_polynomial_degrees(plants) -> None:
    """Pad the members' polynomials to common degrees (the same values, bit for bit)."""
    devs = [p.coefficients().device for p in plants]
    if any(d is None or not d.poly for d in devs):
        return
    deg_k = max(d.deg[0] for d in devs)
    deg_d = max(d.deg[1] for d in devs)
    for p, d in zip(plants, devs):
        if d.deg != (deg_k, deg_d):
            padded = d._replace(poly=pad_coefficients(d.poly, d.deg, deg_k, deg_d),
                                deg=(deg_k, deg_d))
            p._dev = padded
            p._c = p._c._replace(device=padded)


def run(cfgs: Sequence[GyroConfig], duration_s: Optional[float] = None, fast: bool = False,
        threads: Optional[int] = None, progress: Optional[bool] = False,
        designs: Optional[Sequence[LoopDesign]] = None) -> EnsembleResult:
    """
    Run the members together for ``duration_s`` simulated seconds (default: the configs').

    ``fast=False``: the plain step code on stacked (M,) arrays (the
    specification); ``fast=True``: the compiled kernel
    (:func:`mems_gyro_core.fast_engine.run_ensemble`) on ``threads`` threads.
    Either way member i's streams equal ``engine.run(cfgs[i], duration_s)``.
    """
    cfgs = list(cfgs)
    check_members(cfgs)
    designs = list(designs) if designs is not None else build_designs(cfgs)
    if fast:
        return fast_engine.run_ensemble(designs, duration_s, threads=threads)
    d0 = designs[0]
    n = d0.timebase.samples_in(d0.cfg.duration_s if duration_s is None else duration_s)
    plant, ctrl, addon = stacked_blocks(designs)
    out, _, wall = run_loop(d0, n, plant, ctrl, addon, progress=progress, label='ensemble',
                            new_stamps=list, new_values=list)
    M = len(designs)
    streams = {}
    for name, (st, vals) in out.items():
        if not st:
            continue
        if name == 'rate_input':
            v = np.asarray(vals, dtype=np.float64)
        else:
            v = np.stack([np.broadcast_to(np.asarray(x, dtype=np.float64), (M,))
                         for x in vals], axis=1)
        streams[name] = Stream(np.asarray(st, dtype=np.int64), v)
    return EnsembleResult(designs, n, wall, streams, 'plain')
