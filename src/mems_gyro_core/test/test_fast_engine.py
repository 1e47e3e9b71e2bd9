"""The compiled kernel (fast_engine) against the plain reference engine: equal bit for bit.

No timing here: speed is measured by ``make bench``.
"""

import numpy as np
import pytest

from mems_gyro_core import engine, fast_engine
from mems_gyro_core.blocks import NOISE_CHUNK_SAMPLES, NoiseSource
from mems_gyro_core.design import build_design
from mems_gyro_core.scenario import ScenarioSampler

pytestmark = pytest.mark.skipif(not fast_engine.HAVE_NUMBA, reason='numba not installed')


def assert_same_streams(ref, got):
    assert sorted(ref.streams) == sorted(got.streams)
    for name, s in ref.streams.items():
        t = got.streams[name]
        assert len(s.values) > 0, name
        np.testing.assert_array_equal(t.stamps_ns, s.stamps_ns, err_msg=name)
        assert t.values.dtype == s.values.dtype == np.float64
        # bit for bit (also the sign of zeros)
        np.testing.assert_array_equal(t.values.view(np.uint64), s.values.view(np.uint64), err_msg=name)


def test_kernel_equals_engine_on_r1_with_noise(r1_cfg):
    # 0.06 s = 72,8xx samples: 18 noise chunks and more than one kernel call (16 chunks each)
    d = build_design(r1_cfg)
    n = d.timebase.samples_in(0.06)
    assert n > fast_engine.SUPER_CHUNKS * NOISE_CHUNK_SAMPLES
    assert_same_streams(engine.run(d, 0.06), fast_engine.run(d, 0.06))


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
    # noise off, k_xy drift, a 4th-order band-pass and a 4th-order low-pass (two sections each), and a
    # scenario the rate table evaluates sample by sample (sine) summed with vectorised parts
    cfg = r1_cfg.with_values({
        'noise.enabled': False, 'scenario.quadrature_drift_per_s': 5.0, 'addon.bpf_order': 4,
        'demodulator.lpf_order': 4, 'scenario.components': ['step', 'sine', 'ramp'],
        'scenario.step.time_s': 0.003, 'scenario.sine.frequency_hz': 300.0, 'scenario.ramp.slope_rad_s2': 20.0,
        'scenario.ramp.start_s': 0.002, 'scenario.ramp.end_s': 0.008})
    assert_same_streams(engine.run(cfg, 0.012), fast_engine.run(cfg, 0.012))


def test_variant_file_equals_engine():
    from core_testdata import VARIANT
    from mems_gyro_core.params import load_config
    cfg = load_config(VARIANT)
    assert_same_streams(engine.run(cfg, 0.006), fast_engine.run(cfg, 0.006))


@pytest.mark.parametrize('components', [['step'], ['constant', 'step', 'ramp'], ['sine'], ['chirp', 'step']])
def test_rate_values_equal_the_sampler(r1_cfg, components):
    cfg = r1_cfg.with_values({'scenario.components': components, 'scenario.constant.rate_rad_s': 0.3,
                              'scenario.step.time_s': 0.00123, 'scenario.ramp.start_s': 0.0005,
                              'scenario.ramp.end_s': 0.004})
    sampler = ScenarioSampler(cfg)
    got = fast_engine.profile_values(cfg.scenario, sampler, 7, 700)
    want = np.array([sampler.sample(j)[1] for j in range(7, 700)])
    np.testing.assert_array_equal(got.view(np.uint64), want.view(np.uint64))


def test_compiled_normals_equal_numpy():
    # the compiled fill must give numpy's stream exactly, tail draws included (~1 % of draws)
    for seed in (1, 12345):
        a = np.empty(3 * NOISE_CHUNK_SAMPLES * 40)
        fast_engine.fill_normals(np.random.Generator(np.random.PCG64(seed)), a)
        b = np.random.Generator(np.random.PCG64(seed)).standard_normal(len(a))
        np.testing.assert_array_equal(a.view(np.uint64), b.view(np.uint64))
    # and it is NoiseSource's stream, chunk by chunk
    src = NoiseSource(7)
    got = [x for _ in range(NOISE_CHUNK_SAMPLES + 5) for x in src.take3()]
    buf = np.empty(2 * 3 * NOISE_CHUNK_SAMPLES)
    rng = np.random.Generator(np.random.PCG64(7))
    fast_engine.fill_normals(rng, buf[:3 * NOISE_CHUNK_SAMPLES])
    fast_engine.fill_normals(rng, buf[3 * NOISE_CHUNK_SAMPLES:])
    assert got == buf[:len(got)].tolist()


def test_rate_table_equals_rate_hold(r1_cfg):
    # the rate each loop sample holds, as engine.run_loop gets it from RateHold, across chunk boundaries
    from mems_gyro_core.blocks import RateHold
    cfg = r1_cfg.with_values({'scenario.components': ['step', 'sine'], 'scenario.step.time_s': 0.001,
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
