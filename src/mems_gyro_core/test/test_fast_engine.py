"""
The compiled kernel (fast_engine) against the plain reference engine: equal bit for bit.

No timing here: speed is measured by ``make bench``.
"""

from mems_gyro_core import engine, fast_engine
from mems_gyro_core.blocks import NOISE_CHUNK_SAMPLES
from mems_gyro_core.design import build_design
from mems_gyro_core.jit import HAVE_NUMBA
from mems_gyro_core.scenario import ScenarioSampler
import numpy as np
import pytest

pytestmark = pytest.mark.skipif(not HAVE_NUMBA, reason='numba not installed')


def assert_same_streams(ref, got):
    assert sorted(ref.streams) == sorted(got.streams)
    for name, s in ref.streams.items():
        t = got.streams[name]
        assert len(s.values) > 0, name
        np.testing.assert_array_equal(t.stamps_ns, s.stamps_ns, err_msg=name)
        assert t.values.dtype == s.values.dtype == np.float64
        # bit for bit (also the sign of zeros)
        np.testing.assert_array_equal(t.values.view(np.uint64), s.values.view(np.uint64),
                                      err_msg=name)


def test_kernel_equals_engine_on_r1_with_noise(r1_cfg):
    # 0.06 s = 72,8xx samples: 18 noise chunks, two kernel calls, 11 imu/data_raw outputs
    d = build_design(r1_cfg)
    n = d.timebase.samples_in(0.06)
    assert n > fast_engine.CHUNK_SAMPLES > 3 * NOISE_CHUNK_SAMPLES
    ref = engine.run(d, 0.06)
    assert len(ref.streams['imu/data_raw'].values) == 11
    assert_same_streams(ref, fast_engine.run(d, 0.06))


@pytest.mark.parametrize('values', [
    {'addon.enabled': False},
    {'addon.staleness_blocks': 0},
    {'addon.staleness_blocks': 2},
    {'addon.staleness_blocks': 2, 'addon.block_samples': 50, 'gyro.mode_mismatch': 0.002},
], ids=['addon_off', 'staleness0', 'staleness2', 'staleness2_block50_mismatch'])
def test_kernel_equals_engine_variants(r1_cfg, values):
    cfg = r1_cfg.with_values(values)
    assert_same_streams(engine.run(cfg, 0.012), fast_engine.run(cfg, 0.012))


def test_kernel_equals_engine_noise_off_drift_and_summed_scenario(r1_cfg):
    # noise off, k_xy drift, a 4th-order band-pass and a 4th-order low-pass (two sections each),
    # and a scenario the rate table evaluates sample by sample (sine) summed with vectorised parts
    cfg = r1_cfg.with_values({
        'noise.enabled': False, 'scenario.quadrature_drift_per_s': 5.0, 'addon.bpf_order': 4,
        'demodulator.lpf_order': 4, 'scenario.components': ['step', 'sine', 'ramp'],
        'scenario.step.time_s': 0.003, 'scenario.sine.frequency_hz': 300.0,
        'scenario.ramp.slope_rad_s2': 20.0,
        'scenario.ramp.start_s': 0.002, 'scenario.ramp.end_s': 0.008})
    assert_same_streams(engine.run(cfg, 0.012), fast_engine.run(cfg, 0.012))


def test_variant_file_equals_engine():
    from core_testdata import VARIANT
    from mems_gyro_core.params import load_config
    cfg = load_config(VARIANT)
    assert_same_streams(engine.run(cfg, 0.006), fast_engine.run(cfg, 0.006))


@pytest.mark.parametrize('components',
                         [['step'], ['constant', 'step', 'ramp'], ['sine'], ['chirp', 'step']])
def test_rate_values_equal_the_sampler(r1_cfg, components):
    cfg = r1_cfg.with_values({'scenario.components': components,
                              'scenario.constant.rate_rad_s': 0.3,
                              'scenario.step.time_s': 0.00123, 'scenario.ramp.start_s': 0.0005,
                              'scenario.ramp.end_s': 0.004})
    sampler = ScenarioSampler(cfg)
    got = fast_engine.profile_values(cfg.scenario, sampler, 7, 700)
    want = np.array([sampler.sample(j)[1] for j in range(7, 700)])
    np.testing.assert_array_equal(got.view(np.uint64), want.view(np.uint64))


def test_rate_table_equals_rate_hold(r1_cfg):
    # the rate each loop sample holds, as engine.run_loop gets it from RateHold, across chunk
    # boundaries
    from mems_gyro_core.blocks import RateHold
    cfg = r1_cfg.with_values({'scenario.components': ['step', 'sine'],
                              'scenario.step.time_s': 0.001,
                              'scenario.sample_rate_hz': 77777.0})
    d = build_design(cfg)
    sampler, hold, j = ScenarioSampler(cfg), RateHold(), 0
    want = []
    for k in range(9000):
        ts = d.timebase.stamp_ns(k)
        while not hold.ready(ts):
            hold.push(*sampler.sample(j))
            j += 1
        want.append(hold.value_at(ts))
    table = fast_engine.RateTable(d)
    got = np.concatenate([table.rates(k0, min(9000, k0 + 4096)) for k0 in range(0, 9000, 4096)])
    np.testing.assert_array_equal(got.view(np.uint64), np.array(want).view(np.uint64))


class HeldSteps:
    """A rate source: per-sample rates of its own (what gyro_sensor gives the kernel)."""

    def __init__(self, values_rad_s, every):
        self.values = np.asarray(values_rad_s, dtype=np.float64)
        self.every = every

    def rates(self, k0, k1):
        i = np.arange(k0, k1) // self.every
        return self.values[np.minimum(i, len(self.values) - 1)]


def test_rate_source_runs_the_same_loop_in_both_engines(r1_cfg):
    source = HeldSteps([0.0, 0.2, -0.1, 0.05, 1.0], every=2500)
    ref = engine.run(r1_cfg, 0.01, rate_source=source)
    assert_same_streams(ref, fast_engine.run(r1_cfg, 0.01, rate_source=source))
    # and it is not the scenario's run
    assert not np.array_equal(ref.streams['rate_estimate'].values,
                              engine.run(r1_cfg, 0.01).streams['rate_estimate'].values)


def test_loop_stream_equals_single_runs_of_each_axis(r1_cfg):
    """A triad: three gyros of their own, each with its own rate, in chunks of any size."""
    cfgs = [r1_cfg.with_values({'noise.seed': 7, 'gyro.mode_mismatch': 0.001}),
            r1_cfg.with_values({'noise.seed': 8, 'gyro.cross_stiffness_n_per_m': -0.05}),
            r1_cfg.with_values({'noise.seed': 9, 'gyro.sense_quality_factor': 9000.0})]
    designs = [build_design(c) for c in cfgs]
    sources = [HeldSteps([0.1, -0.3], 4000), HeldSteps([0.0, 0.02, 0.5], 3000),
               HeldSteps([-0.2], 1)]
    n = designs[0].timebase.samples_in(0.012)
    rates = np.stack([s.rates(0, n) for s in sources])
    stream = fast_engine.LoopStream(designs)
    outs = []
    k = 0
    for size in (1, 5000, 77, 6000, n):   # uneven chunks, the last one the rest
        size = min(size, n - k)
        outs.append(stream.advance(rates[:, k:k + size]))
        k += size
    assert stream.k == n
    imu = np.concatenate([o.imu.rate for o in outs], axis=1)
    est = np.concatenate([o.estimates.rate for o in outs], axis=1)
    conv = np.concatenate([o.estimates.conventional_rate for o in outs], axis=1)
    stamps = np.concatenate([o.imu.stamps_ns for o in outs])
    np.testing.assert_array_equal(stamps, [5_000_000, 10_000_000])   # exactly j / 200 Hz
    for m, (d, src) in enumerate(zip(designs, sources)):
        ref = engine.run(d, 0.012, rate_source=src)
        for got, name in ((imu[m], 'imu/data_raw'), (est[m], 'rate_estimate'),
                          (conv[m], 'conventional/rate_estimate')):
            want = ref.streams[name].values
            np.testing.assert_array_equal(got.view(np.uint64), want.view(np.uint64),
                                          err_msg=f'axis {m} {name}')


@pytest.mark.parametrize('members,group', [(5, 64), (17, 16), (3, 2), (40, 64)])
def test_lane_widths_and_groups_do_not_change_a_member(r1_cfg, members, group):
    """Idle lanes (a width of 4, 16 or 64 lanes per call) and groups leave each member its own."""
    cfgs = [r1_cfg.with_values({'noise.seed': 20 + i, 'gyro.mode_mismatch': 1e-4 * i})
            for i in range(members)]
    designs = [build_design(c) for c in cfgs]
    res = fast_engine.run_ensemble(designs, 0.003, threads=2, group=group)
    for i in (0, members // 2, members - 1):
        ref = engine.run(designs[i], 0.003)
        got = res.member(i)
        for name, s in ref.streams.items():
            np.testing.assert_array_equal(got.streams[name].values.view(np.uint64),
                                          s.values.view(np.uint64), err_msg=f'{i} {name}')


def test_the_kernel_refuses_to_load_with_a_copy_width_its_copy_does_not_write(tmp_path):
    """_copy_tables writes out four lanes; a TABLES_COPIED_AT edited alone stops the import."""
    import importlib.util
    from mems_gyro_core import kernel
    src = open(kernel.__file__).read()
    assert src.count('TABLES_COPIED_AT = 4\n') == 1
    edited = tmp_path / 'kernel_edited.py'
    edited.write_text(src.replace('TABLES_COPIED_AT = 4\n', 'TABLES_COPIED_AT = 8\n'))
    spec = importlib.util.spec_from_file_location('mems_gyro_core.kernel_edited', edited)
    module = importlib.util.module_from_spec(spec)
    with pytest.raises(ImportError, match='TABLES_COPIED_AT is 8, but _copy_tables writes out 4'):
        spec.loader.exec_module(module)


def test_loop_stream_refuses_bad_rates(r1_cfg):
    stream = fast_engine.LoopStream([build_design(r1_cfg)] * 2)
    with pytest.raises(ValueError, match='2 members'):
        stream.advance(np.zeros((3, 10)))
    from mems_gyro_core.blocks import InputError
    with pytest.raises(InputError, match='non-finite'):
        stream.advance(np.array([[0.0, np.nan], [0.0, 0.0]]))
    assert stream.k == 0     # nothing was integrated


def test_kernel_traces_equal_the_engines(r1_cfg):
    """Check fast_engine.run(trace_every=N): raw estimates every N samples, as engine.run."""
    ref = engine.run(r1_cfg, 0.004, trace=True, trace_every=64)
    got = fast_engine.run(r1_cfg, 0.004, trace_every=64)
    assert_same_streams(ref, got)
    for name in ('rate_hat', 'quad_hat', 't_s'):
        np.testing.assert_array_equal(got.traces[name].view(np.uint64),
                                      ref.traces[name].view(np.uint64), err_msg=name)
    assert len(got.traces['rate_hat']) == -(-ref.samples // 64)
