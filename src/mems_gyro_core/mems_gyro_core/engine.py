"""Reference engine: the loop's step objects wired together in one process.

It follows the graph's multi-rate schedule exactly (scenario samples held by
stamp, compensation applied with the configured staleness), so a run of the
ROS graph on the same configuration produces the same numbers, bit for bit.
"""

from __future__ import annotations

import time
from array import array
from dataclasses import dataclass, field
from typing import Callable, Dict, Optional

import numpy as np

from .blocks import AdaptiveAddon, ForceBalanceController, OutputDecimator, RateHold, SensePlant
from .design import LoopDesign, build_design
from .params import GyroConfig
from .progress import Progress
from .scenario import ScenarioSampler


@dataclass
class Stream:
    """A stamped scalar stream, as a topic would carry it."""

    stamps_ns: np.ndarray
    values: np.ndarray

    @property
    def t_s(self) -> np.ndarray:
        return self.stamps_ns * 1e-9


@dataclass
class RunResult:
    design: LoopDesign
    samples: int
    wall_s: float
    streams: Dict[str, Stream]
    traces: Dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def samples_per_s(self) -> float:
        return self.samples / self.wall_s if self.wall_s > 0 else float('nan')


def run(cfg_or_design, duration_s: Optional[float] = None, trace: bool = False,
        progress: Optional[bool] = None, label: str = 'reference engine', trace_every: int = 1) -> RunResult:
    """Run one gyro for ``duration_s`` simulated seconds (default: the config's).

    Streams (SI): ``rate_estimate``, ``quadrature_estimate`` (adaptive, when
    enabled), ``conventional/rate_estimate``, ``conventional/quadrature_estimate``
    and ``rate_input`` (the true rate, boxcar-averaged like the estimates), all
    at the output rate and stamped like the graph's messages.  With
    ``trace``, arrays of the raw (not averaged) estimates, u_C and the true
    rate, every ``trace_every`` samples.
    """
    d = cfg_or_design if isinstance(cfg_or_design, LoopDesign) else build_design(cfg_or_design)
    cfg: GyroConfig = d.cfg
    n = d.timebase.samples_in(cfg.duration_s if duration_s is None else duration_s)
    plant = SensePlant(d)
    ctrl = ForceBalanceController(d)
    addon = AdaptiveAddon(d) if cfg.addon.enabled else None
    out, tr, wall = run_loop(d, n, plant, ctrl, addon, trace=trace, progress=progress, label=label,
                             trace_every=trace_every)
    streams = {name: Stream(np.frombuffer(a, dtype=np.int64).copy(), np.frombuffer(b, dtype=np.float64).copy())
               for name, (a, b) in out.items() if len(a)}
    traces = {}
    if trace:
        s = d.scales
        traces = {name: np.frombuffer(a, dtype=np.float64).copy() for name, a in tr.items() if len(a)}
        if 'rate_hat' in traces:
            traces['rate_hat'] = traces['rate_hat'] * s.omega0_rad_s
            traces['quad_hat'] = traces['quad_hat'] * (0.5 * s.omega0_rad_s)
        traces['t_s'] = np.arange(0, n, trace_every) * d.timebase.period_s
    return RunResult(d, n, wall, streams, traces)


STREAM_NAMES = ('rate_estimate', 'quadrature_estimate', 'conventional/rate_estimate',
                'conventional/quadrature_estimate', 'rate_input')


def run_loop(d: LoopDesign, n: int, plant, ctrl, addon, trace: bool = False, progress: Optional[bool] = None,
             label: str = 'reference engine', trace_every: int = 1,
             new_stamps: Callable[[], list] = lambda: array('q'), new_values: Callable[[], list] = lambda: array('d')):
    """The schedule of one run: samples 0..n-1 through the given step objects.

    ``run`` passes one gyro's step objects and array('q')/array('d')
    containers; :mod:`mems_gyro_core.ensemble` passes stacked ones (every
    float an (M,) array) and lists.  Returns (streams as {name: (stamps,
    values)}, traces, wall seconds of the loop).
    """
    cfg: GyroConfig = d.cfg
    tb = d.timebase
    sampler = ScenarioSampler(cfg)
    hold = RateHold()
    true_out = OutputDecimator(d.output_decimation)

    out = {name: (new_stamps(), new_values()) for name in STREAM_NAMES}
    tr = {name: new_values() for name in ('rate_hat', 'quad_hat', 'u_c', 'rate_true')} if trace else {}
    prog = Progress(n, tb.sample_rate_hz, label, enabled=progress)
    j = 0
    t0 = time.perf_counter()
    stamp = tb.stamp_ns
    for k in range(n):
        ts = stamp(k)
        while not hold.ready(ts):
            hold.push(*sampler.sample(j))
            j += 1
        rate = hold.value_at(ts)
        _, _, y = plant.measure()
        force, uc = ctrl.step(k, y)
        plant.advance(force, rate)
        conv = ctrl.conventional
        if conv is not None:
            s = out['conventional/rate_estimate']
            s[0].append(ts)
            s[1].append(conv[0])
            s = out['conventional/quadrature_estimate']
            s[0].append(ts)
            s[1].append(conv[1])
        m = true_out.push(rate)
        if m is not None:
            s = out['rate_input']
            s[0].append(ts)
            s[1].append(m)
        if addon is not None:
            comp = addon.step(k, uc)
            if comp is not None:
                ctrl.offer_compensation(comp)
            est = addon.estimate
            if est is not None:
                s = out['rate_estimate']
                s[0].append(ts)
                s[1].append(est[0])
                s = out['quadrature_estimate']
                s[0].append(ts)
                s[1].append(est[1])
        if trace and k % trace_every == 0:
            if addon is not None:
                tr['rate_hat'].append(addon.rate)
                tr['quad_hat'].append(addon.quad)
            tr['u_c'].append(uc)
            tr['rate_true'].append(rate)
        prog.update(k)
    wall = time.perf_counter() - t0
    prog.close(n)
    return out, tr, wall
