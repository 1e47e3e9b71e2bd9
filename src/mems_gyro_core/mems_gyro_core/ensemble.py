"""Monte Carlo ensemble: M gyros with their own imperfections and noise seeds, stepped together.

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
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Sequence

import numpy as np

from .blocks import (AdaptiveAddon, EnsembleNoiseSource, ForceBalanceController, NoiseSource, SensePlant,
                     all_finite)
from .design import LoopDesign, build_design
from .engine import RunResult, Stream, run_loop
from .params import ConfigError, GyroConfig

_STACKED_MODULES = ('mems_gyro_core.blocks', 'mems_gyro_core.filters')


# ---------------------------------------------------------------------------
# stacking step objects
# ---------------------------------------------------------------------------
def _float_bits_equal(values: Sequence[float]) -> bool:
    a = np.asarray(values, dtype=np.float64)
    return bool((a.view(np.uint64) == a.view(np.uint64)[0]).all())


def stack(values: Sequence[Any], where: str = 'object') -> Any:
    """One value that stands for the M members' ``values`` in the step code.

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
            raise ConfigError(f'ensemble members differ in the length of {where} (filter orders and '
                              'samples per cycle must be equal)')
        items = [stack([v[i] for v in values], f'{where}[{i}]') for i in range(len(v0))]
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
        raise ConfigError(f'ensemble members differ in {where} ({v0!r}): they must share mass, drive stiffness '
                          'and length scale (one sample rate)')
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
# members
# ---------------------------------------------------------------------------
SCHEDULE_KEYS = ('gyro.mass_kg', 'gyro.drive_stiffness_n_per_m', 'gyro.length_scale_m', 'loop.samples_per_cycle',
                 'noise.enabled', 'addon.enabled', 'addon.block_samples', 'addon.staleness_blocks',
                 'addon.bpf_order', 'demodulator.lpf_order', 'output_rate_hz', 'duration_s')


def check_members(cfgs: Sequence[GyroConfig]) -> None:
    """The members must share one schedule (see the module docstring)."""
    if not cfgs:
        raise ConfigError('an ensemble needs at least one member')
    c0 = cfgs[0]
    for i, c in enumerate(cfgs[1:], start=1):
        if c.scenario != c0.scenario:
            raise ConfigError(f'ensemble member {i} has another scenario: the members share one true rate')
        for key in SCHEDULE_KEYS:
            if _value_of(c0, key) != _value_of(c, key):
                raise ConfigError(f'ensemble member {i}: {key} = {_value_of(c, key)!r} differs from member 0 '
                                  f'({_value_of(c0, key)!r}); it fixes the schedule, which the members share')


def _value_of(cfg: GyroConfig, key: str):
    sect, _, name = key.partition('.')
    if key == 'loop.samples_per_cycle':
        return cfg.samples_per_cycle
    if not name:
        return getattr(cfg, sect)
    return getattr(getattr(cfg, sect), name)


def monte_carlo_configs(base: GyroConfig, members: int, seed: int = 0, mismatch_std: float = 1e-3,
                        kxy_rel_std: float = 0.5, q_rel_std: float = 0.1, dxy_std: float = 0.0,
                        first_noise_seed: Optional[int] = None) -> List[GyroConfig]:
    """``members`` configurations of ``base`` with random fabrication imperfections.

    Mode mismatch ~ N(base, mismatch_std), k_xy ~ base (1 + N(0, kxy_rel_std)),
    Q_y ~ base (1 + N(0, q_rel_std)) (clipped positive), d_xy ~ base + N(0, dxy_std),
    noise seed first_noise_seed + i (default: base seed + i).  Drawn from
    ``numpy.random.default_rng(seed)``, so the set is reproducible.
    """
    rng = np.random.default_rng(seed)
    g = base.gyro
    s0 = base.noise.seed if first_noise_seed is None else first_noise_seed
    mm = g.mode_mismatch + mismatch_std * rng.standard_normal(members)
    kxy = g.cross_stiffness_n_per_m * (1.0 + kxy_rel_std * rng.standard_normal(members))
    q = g.sense_quality_factor * np.maximum(0.05, 1.0 + q_rel_std * rng.standard_normal(members))
    dxy = g.cross_damping_n_s_per_m + dxy_std * rng.standard_normal(members)
    out = []
    for i in range(members):
        out.append(base.with_values({
            'gyro.mode_mismatch': float(np.clip(mm[i], -0.2, 0.2)),
            'gyro.cross_stiffness_n_per_m': float(kxy[i]),
            'gyro.sense_quality_factor': float(max(1.0, q[i])),
            'gyro.cross_damping_n_s_per_m': float(np.clip(dxy[i], -1.0, 1.0)),
            'noise.seed': int(s0 + i),
        }))
    return out


def build_designs(cfgs: Sequence[GyroConfig]) -> List[LoopDesign]:
    """One LoopDesign per member (members with equal configurations share one)."""
    cache: Dict[Any, LoopDesign] = {}
    out = []
    for c in cfgs:
        key = tuple(sorted((k, repr(v)) for k, v in c.flat.items()))
        d = cache.get(key)
        if d is None:
            d = cache[key] = build_design(c)
        out.append(d)
    return out


# ---------------------------------------------------------------------------
# results
# ---------------------------------------------------------------------------
@dataclass
class EnsembleResult:
    """The members' output streams: ``streams[name].values`` has shape (M, n_out)."""

    designs: List[LoopDesign]
    samples: int
    wall_s: float
    streams: Dict[str, Stream]
    kind: str = 'plain'
    traces: Dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def members(self) -> int:
        return len(self.designs)

    @property
    def gyro_samples_per_s(self) -> float:
        return self.members * self.samples / self.wall_s if self.wall_s > 0 else float('nan')

    def member(self, i: int) -> RunResult:
        """Member i's run, shaped like ``engine.run``'s result."""
        streams = {}
        for name, s in self.streams.items():
            v = s.values if s.values.ndim == 1 else s.values[i]
            streams[name] = Stream(s.stamps_ns, np.ascontiguousarray(v))
        return RunResult(self.designs[i], self.samples, self.wall_s, streams)


# ---------------------------------------------------------------------------
# running
# ---------------------------------------------------------------------------
def stacked_blocks(designs: Sequence[LoopDesign]):
    """(plant, controller, add-on or None): the members' step objects stacked into one each."""
    plants = [SensePlant(d) for d in designs]
    ctrls = [ForceBalanceController(d) for d in designs]
    plant = stack(plants, 'plant')
    ctrl = stack(ctrls, 'controller')
    addon = None
    if designs[0].cfg.addon.enabled:
        addon = stack([AdaptiveAddon(d) for d in designs], 'add-on')
    return plant, ctrl, addon


def run(cfgs: Sequence[GyroConfig], duration_s: Optional[float] = None, fast: bool = False,
        threads: Optional[int] = None, progress: Optional[bool] = False,
        designs: Optional[Sequence[LoopDesign]] = None) -> EnsembleResult:
    """Run the members together for ``duration_s`` simulated seconds (default: the configs').

    ``fast=False``: the plain step code on stacked (M,) arrays (the
    specification); ``fast=True``: the compiled kernel
    (:func:`mems_gyro_core.fast_engine.run_ensemble`) on ``threads`` threads.
    Either way member i's streams equal ``engine.run(cfgs[i], duration_s)``.
    """
    cfgs = list(cfgs)
    check_members(cfgs)
    designs = list(designs) if designs is not None else build_designs(cfgs)
    if fast:
        from . import fast_engine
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
            v = np.stack([np.broadcast_to(np.asarray(x, dtype=np.float64), (M,)) for x in vals], axis=1)
        streams[name] = Stream(np.asarray(st, dtype=np.int64), v)
    return EnsembleResult(designs, n, wall, streams, 'plain')
