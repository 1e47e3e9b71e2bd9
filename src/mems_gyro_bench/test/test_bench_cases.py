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
The before/after and gyro_sensor cases' pieces on tiny inputs (nothing timed is asserted).

The baseline's wiring (an exported revision, a build found and reused, the
environment that swaps this workspace's install for the baseline's), the
engine worker's protocol, the consumer's tally, the figures of one run, and
the table rows and findings the report prints from them.
"""

import argparse
import io
import json
import math
import os
from pathlib import Path
import struct
import subprocess
import threading

from mems_gyro_bench import baseline, baseline_case, cli, config, engine_worker, imu_counter
from mems_gyro_bench import report, sensor_case, table
from mems_gyro_bench.results import Results
from mems_gyro_testing import params_file
import pytest


def _git(repo, *args):
    subprocess.run(['git', *args], cwd=repo, check=True, capture_output=True,
                   env={**os.environ, 'GIT_AUTHOR_NAME': 't', 'GIT_AUTHOR_EMAIL': 't@e.org',
                        'GIT_COMMITTER_NAME': 't', 'GIT_COMMITTER_EMAIL': 't@e.org'})


@pytest.fixture
def repo(tmp_path):
    """Make a git repository with two commits of a config/r1_paper.yaml."""
    r = tmp_path / 'repo'
    (r / 'config').mkdir(parents=True)
    _git(r, 'init', '-q')
    (r / 'config' / 'r1_paper.yaml').write_text('old: 1\n')
    _git(r, 'add', '.')
    _git(r, 'commit', '-qm', 'old')
    (r / 'config' / 'r1_paper.yaml').write_text('new: 2\n')
    _git(r, 'commit', '-qam', 'new')
    return r


def _fake_install(root: Path, pkg: str = 'mems_gyro_core') -> Path:
    """Make an install base indexing one package; its local_setup.bash puts it on the paths."""
    prefix = root / pkg
    (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages').mkdir(parents=True)
    (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / pkg).write_text('')
    site = prefix / 'lib' / 'python3' / 'site-packages'
    site.mkdir(parents=True)
    (root / 'local_setup.bash').write_text(
        f'export AMENT_PREFIX_PATH="{prefix}${{AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}}"\n'
        f'export PYTHONPATH="{site}${{PYTHONPATH:+:$PYTHONPATH}}"\n'
        'export FAKE_TREE=sourced\n')
    return root


def test_without_install_drops_only_the_workspaces_entries(tmp_path):
    ws = _fake_install(tmp_path / 'ws' / 'install')
    env = {'AMENT_PREFIX_PATH': f'{ws}/mems_gyro_core:/venv',
           'PYTHONPATH': f'{ws}/mems_gyro_core/lib/python3/site-packages',
           'PATH': f'/venv/bin:{ws}/mems_gyro_nodes/bin:/usr/bin', 'OTHER': 'kept'}
    assert baseline.workspace_install(env) == ws.resolve()
    out = baseline.without_install(env, baseline.workspace_install(env))
    assert out['AMENT_PREFIX_PATH'] == '/venv'
    assert 'PYTHONPATH' not in out
    assert out['PATH'] == '/venv/bin:/usr/bin' and out['OTHER'] == 'kept'
    # a prefix that merely starts with the same letters stays
    env2 = {'AMENT_PREFIX_PATH': f'{ws}2/x:{ws}/mems_gyro_core'}
    assert baseline.without_install(env2, ws)['AMENT_PREFIX_PATH'] == f'{ws}2/x'


def test_tree_env_swaps_this_install_for_the_baselines(tmp_path):
    ws = _fake_install(tmp_path / 'ws' / 'install')
    old = _fake_install(tmp_path / 'old' / 'install')
    base = dict(os.environ)
    base.update({'AMENT_PREFIX_PATH': f'{ws}/mems_gyro_core',
                 'PYTHONPATH': f'{ws}/mems_gyro_core/lib/python3/site-packages'})
    tree = baseline.Tree(label='abc1234', params='p.yaml', install=old)
    env = tree.env(base)
    assert env['FAKE_TREE'] == 'sourced'
    assert str(ws) not in env['AMENT_PREFIX_PATH'] + env['PYTHONPATH']
    assert env['AMENT_PREFIX_PATH'].split(':')[0] == f'{old}/mems_gyro_core'
    paths = env['PYTHONPATH'].split(':')
    assert paths[0] == f'{old}/mems_gyro_core/lib/python3/site-packages'
    assert paths[-1] == baseline.bench_site()    # the worker module, after the old code
    assert baseline.this_tree('p.yaml').env(base) == base


def test_resolve_and_export_a_revision(repo, tmp_path):
    with pytest.raises(baseline.BaselineError, match='no-such-rev'):
        baseline.resolve('no-such-rev', str(repo))
    sha = baseline.resolve('HEAD~1', str(repo))
    assert len(sha) == 40
    dest = tmp_path / 'out' / 'tree'
    baseline.export(sha, dest, str(repo))
    assert (dest / 'config' / 'r1_paper.yaml').read_text() == 'old: 1\n'
    assert not (dest / '.git').exists()


def test_prepare_reuses_a_finished_build_and_refuses_a_broken_one(repo, tmp_path, monkeypatch):
    sha = baseline.resolve('HEAD~1', str(repo))
    root = tmp_path / 'bl' / sha[:12]
    built = []
    monkeypatch.setattr(baseline, 'build', lambda r, env, log: built.append(r))

    def complete():
        (root / 'install').mkdir(parents=True, exist_ok=True)
        (root / 'install' / 'local_setup.bash').write_text('')

    # first time: exported, built (colcon replaced here), stamped
    monkeypatch.setattr(baseline, 'export', lambda s, dest, r: (
        (dest / 'config').mkdir(parents=True), (dest / 'config' / 'r1_paper.yaml').write_text(''),
        complete()))
    tree = baseline.prepare('HEAD~1', str(tmp_path / 'bl'), str(repo))
    assert built == [root] and (root / baseline.STAMP).read_text().strip() == sha
    assert tree.label == sha[:7] and tree.rev == 'HEAD~1' and tree.install == root / 'install'
    assert tree.params == str(root / 'tree' / 'config' / 'r1_paper.yaml')
    # second time: the stamp names the revision, nothing is built again
    tree = baseline.prepare('HEAD~1', str(tmp_path / 'bl'), str(repo))
    assert built == [root] and tree.build_s == 0.0
    # a build without its setup file is refused with the folder named
    (root / 'install' / 'local_setup.bash').unlink()
    with pytest.raises(baseline.BaselineError, match='local_setup.bash'):
        baseline.prepare('HEAD~1', str(tmp_path / 'bl'), str(repo))


def test_cases_take_baseline_exactly_when_named():
    ap = argparse.ArgumentParser()
    assert 'baseline' not in cli.choose_cases(ap, None, None)
    # make bench: every case but the long ones; make bench-full (--full): all
    headline = cli.choose_cases(ap, None, 'e4ea0d6')
    assert 'memory' not in headline and 'baseline' in headline
    assert headline == [c for c in config.ALL_CASES if c not in config.FULL_ONLY_CASES]
    assert cli.choose_cases(ap, None, 'e4ea0d6', full=True) == list(config.ALL_CASES)
    assert cli.choose_cases(ap, 'memory', None) == ['memory']
    assert cli.choose_cases(ap, 'kernel', 'e4ea0d6') == ['kernel', 'baseline']
    with pytest.raises(SystemExit):
        cli.choose_cases(ap, 'baseline', None)
    with pytest.raises(SystemExit):
        cli.choose_cases(ap, 'kernel,nonsense', None)


def test_bench_refuses_a_baseline_that_is_not_a_commit(tmp_path, capsys):
    rc = cli.main(['--quick', '--cases', 'kernel', '--baseline', 'no-such-revision-xyz',
                   '--baseline-dir', str(tmp_path), '--out', str(tmp_path / 'b.md'),
                   '--logs', str(tmp_path / 'logs')])
    assert rc == 2
    assert "--baseline 'no-such-revision-xyz': not a commit" in capsys.readouterr().err


def test_engine_worker_answers_each_request():
    lines = [json.dumps({'engine': 'fast', 'duration_s': 0.0005}), '',
             json.dumps({'engine': 'plain', 'duration_s': 0.0002}),
             json.dumps({'engine': 'warp', 'duration_s': 0.001}), 'not json']
    out = io.StringIO()
    assert engine_worker.serve(os.path.abspath(params_file()), lines, out) == 0
    ready, fast, plain, warp, bad = [json.loads(x) for x in out.getvalue().splitlines()]
    assert ready['ready'] and ready['core'].endswith('mems_gyro_core')
    assert abs(fast['samples'] - 607) <= 1 and fast['wall_s'] > 0 and fast['cpu_s'] >= 0
    assert abs(plain['samples'] - 243) <= 1
    assert 'warp' in warp['error'] and 'error' in bad


def test_best_rates_and_alternation():
    runs = [{'samples': 100, 'wall_s': 2.0, 'cpu_s': 1.0},
            {'samples': 100, 'wall_s': 1.0, 'cpu_s': 0.5}]
    assert baseline_case.best_rates(runs) == (100.0, 200.0)
    wall, cpu = baseline_case.best_rates([{'samples': 1, 'wall_s': 1.0, 'cpu_s': 0.0}])
    assert wall == 1.0 and math.isnan(cpu)        # no CPU time measured: no CPU rate
    assert [baseline_case.round_order(r)[0] for r in range(4)] == ['this', 'old'] * 2


def test_both_trees_graphs_run_on_one_dds_setup_best_of_abba(monkeypatch, tmp_path):
    from mems_gyro_nodes.dds_profile import ENV, PROFILE_FILE, TRANSPORT_ENV
    tree = baseline.this_tree('config/r1_paper.yaml')
    monkeypatch.delenv(ENV, raising=False)
    this_env = baseline_case.graph_env('this', tree)
    assert this_env[TRANSPORT_ENV] == 'shm' and ENV not in this_env
    assert baseline_case.graph_env('old', tree)[ENV] == PROFILE_FILE

    calls = []
    rates = iter([100.0, 80.0, 90.0, 120.0])   # this, old, old, this

    class Graph:

        def __init__(self, rate):
            self.rate, self.cpu_us_per_sample = rate, 1e6 / rate

    def fake_run_graph(params, duration_s, log_dir, ncpu, base_env):
        calls.append((os.path.basename(log_dir), base_env.get(ENV), base_env.get(TRANSPORT_ENV)))
        return Graph(next(rates))
    monkeypatch.setattr(baseline_case, 'run_graph', fake_run_graph)
    monkeypatch.setattr(baseline_case, 'GRAPH_RUNS_PER_TREE', 2)
    assert baseline_case.graph_turns('ab', 3) == list('abbaab')
    bb = baseline_case.BaselineBench.__new__(baseline_case.BaselineBench)
    bb.trees, bb.sizes, bb.ncpu = {'this': tree, 'old': tree}, config.Sizes(), 2
    v = {}
    bb._graphs(v, ('this', 'old'), str(tmp_path))
    assert [c[0] for c in calls] == ['baseline_graph_this_0', 'baseline_graph_old_1',
                                     'baseline_graph_old_2', 'baseline_graph_this_3']
    assert [c[1] for c in calls] == [None, PROFILE_FILE, PROFILE_FILE, None]
    assert [c[2] for c in calls] == ['shm', None, None, 'shm']
    assert v['baseline_graph_this'] == 120.0 and v['baseline_graph_old'] == 90.0
    assert v['baseline_graph/old'] == pytest.approx(120.0 / 90.0)
    assert v['baseline_graph_cpu/old'] == pytest.approx(120.0 / 90.0)


def test_consumer_tally_reads_cdr_stamps():
    def msg(ns):
        return b'\x00\x01\x00\x00' + struct.pack('<iI', ns // 10**9, ns % 10**9) + b'imu_link'
    assert imu_counter.stamp_ns(msg(12_345_000_000_7)) == 12_345_000_000_7
    with pytest.raises(ValueError):
        imu_counter.stamp_ns(b'\x00\x01\x00\x00abc')
    t = imu_counter.Tally(period_ns=5_000_000)
    for i, ns in enumerate((10**9, 10**9 + 5_000_000, 10**9 + 15_000_000)):   # one skipped
        t.add(100.0 + i, imu_counter.stamp_ns(msg(ns)))
    s = t.summary()
    assert s['count'] == 3 and s['irregular'] == 1
    assert s['first_wall'] == 100.0 and s['last_wall'] == 102.0
    assert s['last_stamp_ns'] - s['first_stamp_ns'] == 15_000_000


def test_sensor_figures_of_one_run():
    tally = {'count': 2000, 'first_wall': 10.0, 'last_wall': 12.0, 'first_stamp_ns': 0,
             'last_stamp_ns': 20 * 10**9, 'irregular': 0, 'kernel_busy': 0.875}
    f = sensor_case.figures(tally, 2000, 1.0, 1e6, bare=(50.0, 40.0), chain_ns=25.0)
    assert f['kernel_busy'] == 0.875
    log = '[INFO] [gyro_sensor]: done: 2.0 s simulated, 400 imu/data_raw messages; kernel ' \
        'thread busy 0.9012 of its run'
    assert float(sensor_case._BUSY.search(log).group(1)) == 0.9012
    assert f['rtf'] == pytest.approx(10.0) and f['cpu_rtf'] == pytest.approx(20.0)
    assert f['delivered'] == 1.0 and f['samples_per_s'] == pytest.approx(1e7)
    assert f['/bare'] == pytest.approx(0.5)          # 1e7 samples/s against 2e7
    assert f['_cpu/bare'] == pytest.approx(0.8)      # 2e7 per CPU s against 2.5e7
    assert f['of_bound'] == pytest.approx(0.25)      # 25 ns bound, 100 ns taken
    ov = sensor_case.overrides(3, 1000, 2.5)
    assert ov['sensor.axes'] == 3 and ov['imu.rate_hz'] == 1000.0
    assert ov['sensor.real_time_factor'] == 1e6 and ov['wait_for_observers'] == 1
    assert '--period-ns' in sensor_case.consumer_argv(10, 1000)
    assert f['cores'] == pytest.approx(0.5)          # 1 CPU s over 2 wall s
    assert 'sensor.kernel_cpu' not in ov
    two = sensor_case.overrides(1, 1000, 2.5, sensor_case.TWO_CORES)
    assert two['sensor.kernel_cpu'] == sensor_case.NODE_CPU
    assert sensor_case.node_cpus(sensor_case.TWO_CORES) == sensor_case.CONSUMER_CPU
    assert sensor_case.node_cpus(sensor_case.ONE_CORE) == sensor_case.NODE_CPU
    k1, k2 = sensor_case.key(1, 1000), sensor_case.key(1, 1000, sensor_case.TWO_CORES)
    assert k1 != k2 and k2 + '/bare' in sensor_case.TARGETS
    assert k1 + '/bare' not in sensor_case.TARGETS and k1 + '_rtf' in sensor_case.TARGETS


def test_each_sensor_run_is_held_against_the_bare_kernel_timed_around_it(monkeypatch):
    tally = {'count': 200, 'first_wall': 10.0, 'last_wall': 12.0, 'first_stamp_ns': 0,
             'last_stamp_ns': 20 * 10**9, 'irregular': 0}
    runs = []

    def fake_run(params, axes, rate, d, log_dir, layout):
        runs.append((axes, rate, layout))
        return tally, 1.0, 1e6, ['cmd']

    monkeypatch.setattr(sensor_case, 'run_sensor', fake_run)
    timed = iter([(40.0, 32.0), (60.0, 48.0)])      # before the run, after it
    asked = []

    def bare(axes, cpu):
        asked.append((axes, cpu, len(runs)))
        return next(timed)

    v = {'single_ns': 1000.0, 'single_cpu_ns': 1000.0}   # case 0's, on another core: unused
    sb = sensor_case.SensorBench('p.yaml', {1: 20.0, 3: 1.0})
    sb.measure(v, '/nonexistent', runs=[(1, 200, sensor_case.ONE_CORE)], bare_on_core=bare)
    k = sensor_case.key(1, 200)
    assert asked == [(1, sensor_case.NODE_CPU, 0), (1, sensor_case.NODE_CPU, 1)]
    assert v[f'{k}_bare_ns'] == 50.0 and v[f'{k}_bare_cpu_ns'] == 40.0
    assert v[f'{k}_bare_after/before'] == 1.5
    assert v[f'{k}/bare'] == pytest.approx(0.5)        # 1e7 samples/s against 2e7
    assert v[f'{k}_cpu/bare'] == pytest.approx(0.8)


def _results(rounds, cases=('kernel', 'sensor', 'baseline')):
    r = Results(config.Sizes(), list(cases), 'config/r1_paper.yaml', [],
                {'nproc': 2, 'affinity': [0, 1], 'cpu_model': 'x', 'kernel': 'k', 'python': '3'},
                2, rounds)
    r.extra.update({'baseline': {'rev': 'e4ea0d6', 'label': 'e4ea0d6',
                                 'root': 'out/baseline/e4ea0d6895a2', 'build_s': 30.0},
                    'load_rounds': ['1.00 1.00 1.00', '9.00 5.00 2.00']})
    return r


def test_table_rows_of_the_new_cases_with_targets_marks_and_bounds():
    k = sensor_case.key(1, 200)
    rounds = [{'baseline_fast/old': 0.90, 'baseline_fast_cpu/old': 0.97,
               'baseline_plain/old': 0.80, 'baseline_plain_cpu/old': 0.80,
               'baseline_fast_this': 2e7, 'baseline_fast_this_of_bound': 0.6,
               f'{k}_rtf': 12.0, f'{k}_of_bound': 0.4, f'{k}_cpu_rtf': 14.0,
               f'{k}/bare': 0.7, f'{k}_cpu/bare': 0.9, f'{k}_loop_hz': 1.2e6,
               'ensemble_fast/1thread': 1.6, 'ensemble_fast/1thread_of_bound': 0.8},
              {'baseline_fast/old': 0.94, 'baseline_fast_cpu/old': 0.99,
               'baseline_plain/old': 0.82, 'baseline_plain_cpu/old': 0.82,
               'baseline_fast_this': 2e7, 'baseline_fast_this_of_bound': 0.6,
               f'{k}_rtf': 8.0, f'{k}_of_bound': 0.3, f'{k}_cpu_rtf': 14.0,
               f'{k}/bare': 0.7, f'{k}_cpu/bare': 0.9, f'{k}_loop_hz': 1.2e6,
               'ensemble_fast/1thread': 1.8, 'ensemble_fast/1thread_of_bound': 0.9}]
    r = _results(rounds)
    rows = {row[1]: row for row in table.table_rows(r)}
    fast = rows['kernel: this / e4ea0d6']
    assert fast[0] == '8 before/after' and fast[2] == '0.92' and fast[4:6] == ('>= 0.95', 'NO')
    assert rows['kernel: this / e4ea0d6, in process CPU time'][4:6] == ('>= 0.95', 'yes')
    assert rows['kernel fast_engine.run, R1 noise on, this code [samples/s]'][6] == '0.60'
    rtf = rows['gyro_sensor, one axis, imu/data_raw at 200 Hz: real-time factor, one core '
               '[simulated s per wall s]']
    assert rtf[2:7] == ('10', '8..12', '>= 10', 'yes', '0.35')
    threads = rows['2 threads / one thread']
    assert threads[4:7] == ('>= 1.9', 'NO', '0.85')
    text = report.markdown(r)
    assert '| 8 before/after | plain engine: this / e4ea0d6 | 0.81 |' in text
    assert 'This code spends 23% more CPU per sample than e4ea0d6' in text   # plain: a regression
    assert 'In CPU time it holds' in text                                    # kernel: the machine
    assert 'Missed: `baseline_fast/old` = 0.92' in text
    assert 'gyro_sensor, one axis at 200 Hz, one core: real-time factor 10.00' in text
    assert 'at the start of each round: 1.00 1.00 1.00; 9.00 5.00 2.00' in text
    assert 'exported with `git archive` into `out/baseline/e4ea0d6895a2/tree`' in text


def test_rows_are_left_out_when_not_measured():
    rows = table.table_rows(_results([{'graph': 1000.0}], cases=('graph',)))
    assert [row[0] for row in rows] == ['2 graph']
    assert not {'8 before/after', '9 gyro_sensor'} & {row[0] for row in rows}


def test_the_method_names_what_make_bench_full_adds():
    headline = [c for c in config.ALL_CASES
                if c not in config.FULL_ONLY_CASES + config.OPTIONAL_CASES]
    text = '\n'.join(report._method(_results([{}], cases=headline)))
    assert 'left out of this run: baseline, memory' in text
    assert '`make bench-full` runs baseline, memory)' in text
    text = '\n'.join(report._method(_results([{}], cases=config.ALL_CASES)))
    assert 'left out' not in text


def test_the_report_names_the_make_target_that_wrote_it():
    assert report._make_target(['--baseline', 'e4ea0d6']) == '`make bench`'
    assert report._make_target(['--full', '--baseline', 'e4ea0d6']) == '`make bench-full`'
    assert report._make_target(['--cases', 'memory']) == 'the command'
    assert report._make_target(['--quick', '--full']) == 'the command'


def test_core_scaling_times_each_cpu_alone_then_all_at_once_each_thread_pinned(monkeypatch):
    """What threads can give: the sum over the threads of (time alone / its time beside)."""
    from mems_gyro_bench import kernel_limits
    cpus = sorted(os.sched_getaffinity(0))
    if len(cpus) < 2:
        pytest.skip('one CPU: nothing runs at once')
    ran = []
    ticks = threading.local()

    def fake_fp(m, seed):      # record where it ran
        ran.append((seed, frozenset(os.sched_getaffinity(0))))

    def clock():               # each thread's own: every timed run takes one tick
        ticks.n = getattr(ticks, 'n', 0) + 1
        return float(ticks.n)
    monkeypatch.setattr(kernel_limits, '_fp_throughput', fake_fp)
    monkeypatch.setattr(kernel_limits.time, 'perf_counter', clock)
    before = os.sched_getaffinity(0)
    scaling = kernel_limits.core_scaling(2, repeats=2)
    assert os.sched_getaffinity(0) == before               # the caller's affinity is back
    one, two = frozenset({cpus[0]}), frozenset({cpus[1]})
    for r in range(2):         # after the warm-up, each round: alone, both at once, alone again
        runs = ran[1 + 6 * r:7 + 6 * r]
        assert [cpu for _, cpu in runs[:2]] == [one, two] == [cpu for _, cpu in runs[4:]]
        assert sorted(runs[2:4]) == sorted([(1.0, one), (2.0, two)])   # one thread per CPU
    # every timed run takes one tick of the fake clock, alone or beside: two whole cores
    assert scaling == pytest.approx(2.0)
    assert kernel_limits.core_scaling(1) == 1.0


def test_core_scaling_reads_a_machine_changing_speed_at_its_speed_around_the_run_beside(
        monkeypatch):
    """Alone runs before and after the one beside: a steady change of speed cancels out."""
    from mems_gyro_bench import kernel_limits
    if len(os.sched_getaffinity(0)) < 2:
        pytest.skip('one CPU: nothing runs at once')
    now = threading.local()
    calls = []

    def fake_fp(m, seed):      # the machine speeds up through each round: 3 s, 2 s, 1 s
        main = threading.current_thread() is threading.main_thread()
        if main:
            calls.append(seed)
        phase = (len(calls) - 2) % 4 if main else None
        now.t = getattr(now, 't', 0.0) + (2.0 if phase is None else 3.0 if phase < 2 else 1.0)

    monkeypatch.setattr(kernel_limits, '_fp_throughput', fake_fp)
    monkeypatch.setattr(kernel_limits.time, 'perf_counter', lambda: getattr(now, 't', 0.0))
    # each thread beside the other ran at its CPU's speed of that moment: two whole cores
    assert kernel_limits.core_scaling(2, repeats=3) == pytest.approx(2.0)


def test_the_kernel_findings_split_each_sample_into_its_noise_and_the_rest():
    from mems_gyro_bench import kernel_case
    m = {'limit_chain_ns_per_sample': 10.0, 'limit_chain_ops_per_sample': 13.0,
         'limit_add_latency_ns': 0.7, 'limit_mul_latency_ns': 1.0,
         'limit_normal_ns_1_lanes': 3.0, 'limit_normals_per_gyro_sample': 3.0,
         'single_ns': 24.0, 'single_cpu_ns': 24.0, 'single/latency_bound': 2.4,
         'single_cpu/latency_bound': 2.4, 'triad_ns': 54.0, 'triad_cpu_ns': 54.0,
         'triad/single': 2.25, 'triad_cpu/single_cpu': 2.25,
         'single_quiet_ns': 17.0, 'single_quiet/latency_bound': 1.7, 'single_noise_ns': 7.0,
         'single_draws_ns': 9.0, 'triad_quiet_ns': 26.0, 'triad_quiet/single_quiet': 26 / 17,
         'triad_noise_ns': 28.0, 'triad_draws_ns': 27.0}
    single, triad = kernel_case.findings(m, 2)
    assert ('Without noise the sample takes 17.0 ns (1.70 x the latency bound); the noise adds '
            '7.0 ns, against 9.0 ns of draws at the rate the kernel draws them, so 22% of the '
            'draws overlap the rest of the sample.') in single
    assert '(1.53 x one gyro without noise: its three chains interleave)' in triad
    assert 'the draws do not overlap the rest of the sample' in triad
    assert "the noise alone is 1.17 x one gyro's whole sample" in triad
    m['triad_quiet/single_quiet'] = 2.2
    assert 'its three chains do not interleave' in kernel_case.findings(m, 2)[1]
    # a report of a run before the quiet figures keeps its old sentence
    old = {k: v for k, v in m.items() if 'quiet' not in k and 'noise' not in k
           and 'draws' not in k}
    assert 'do not interleave within the lane loop' in kernel_case.findings(old, 2)[1]


def test_the_ensemble_threads_are_held_against_what_the_cores_gave_at_once():
    from mems_gyro_bench import kernel_case
    m = {'limit_throughput_bound_gyro_samples_per_s': 1.3e8,
         'limit_throughput_ns_per_gyro_sample_per_core': 15.0,
         'limit_normals_per_gyro_sample': 3.0, 'limit_normal_ns_64_lanes': 4.3,
         'limit_flops_per_gyro_sample': 150.0, 'limit_vector_flops_per_ns': 7.0,
         'ensemble_fast_gyro_samples_per_s': 9.8e7, 'ensemble_fast_1thread': 5.2e7,
         'ensemble_fast/1thread': 1.87, 'limit_core_scaling': 1.9}
    notes = ' '.join(kernel_case.findings(m, 2, load='0.5 0.4 0.3'))
    assert 'the machine itself gave 1.90 x one core with 2 cores busy' in notes
    assert 'the threads got 0.98 of what its cores allowed' in notes
    del m['limit_core_scaling']
    assert 'the second core was not free' in ' '.join(kernel_case.findings(m, 2))
    r = _results([{'limit_core_scaling': 1.9}], cases=('kernel',))
    rows = {row[1]: row for row in table.table_rows(r)}
    assert rows['2 cores busy at once / one core, the same arithmetic on each '
                '(what threads can give)'][2] == '1.9'


def test_the_memory_run_takes_its_million_samples_unless_the_graph_is_too_slow_for_them():
    from mems_gyro_bench.session import memory_run_samples
    full = config.Sizes()
    assert full.memory_samples == 1_000_000
    assert memory_run_samples(full, [3500.0, 3300.0, 3900.0]) == (1_000_000, 3500.0)
    assert memory_run_samples(full, []) == (1_000_000, 3000.0)    # no graph case: the guess
    # a graph too slow for them in memory_budget_s: as many as fit, a tenth to spare
    samples, rate = memory_run_samples(full, [1000.0])
    assert rate == 1000.0 and samples == int(0.9 * 1000.0 * full.memory_budget_s) < 1_000_000
    assert memory_run_samples(config.QUICK, [3000.0])[0] == config.QUICK.memory_samples


def test_one_gyro_splits_over_the_cores_and_as_many_gyros_as_cores_get_one_each():
    from mems_gyro_bench.graph_case import loop_cpus
    one = loop_cpus(0, 2)
    assert one == {'plant': 0, 'force_balance': 0, 'adaptive_addon': 1, 'scenario': 1}
    for k in (2, 4):        # every process of gyro i on core i % 2
        for i in range(k):
            assert set(loop_cpus(i, 2, k).values()) == {i % 2}
    assert loop_cpus(1, 2, 2, 'split') == {'plant': 1, 'force_balance': 1,
                                           'adaptive_addon': 0, 'scenario': 0}
    assert set(loop_cpus(1, 2, 1, 'whole').values()) == {1}
    assert set(loop_cpus(3, 1, 4).values()) == {0}          # one core: everything on it
    with pytest.raises(ValueError, match="layout 'diagonal': one of auto, split, whole"):
        loop_cpus(0, 2, 2, 'diagonal')


def test_the_scale_case_says_what_a_core_per_gyro_gave_against_the_split_layout(monkeypatch):
    """K = ncpu runs in both layouts; the report holds them side by side."""
    from mems_gyro_bench import scale_case
    from mems_gyro_bench.graph_case import GraphResult, PlantRun
    runs = []

    def fake_run(params, duration_s, log_dir, k, ncpu, layout):
        runs.append((k, layout))
        cpu_us = {'auto': 350.0 if k < 2 else 400.0, 'split': 500.0}[layout]
        rate = 2.0 / cpu_us * 1e6 if k > 1 else 3000.0
        span = 10_000 * k / rate
        plants = [PlantRun(f'g{i}', 10_000, 0.0, span, span) for i in range(k)]
        g = GraphResult(plants, [], [f'cmd {layout}'])
        g.cpu_s = cpu_us * 1e-6 * 10_000 * k
        return g, {'plant': g.cpu_s / 2, 'force_balance': g.cpu_s / 2}, {
            'voluntary': 150_000.0 * k, 'involuntary': 50_000.0 * k}
    monkeypatch.setattr(scale_case, 'run_scaled', fake_run)
    v, commands = {}, {}
    scale_case.measure(v, 'p.yaml', 0.01, (1, 2, 4), '/tmp/none', 2, commands, say=lambda _: 0)
    assert runs == [(1, 'auto'), (2, 'auto'), (4, 'auto'), (2, 'split')]
    assert sorted(commands) == ['scale1', 'scale2', 'scale2 split', 'scale4']
    assert commands['scale2 split'] == ['cmd split']
    assert v['scale_whole/split'] == pytest.approx(500.0 / 400.0)
    assert v['scale_split_cpu/whole_cpu'] == pytest.approx(1.25)
    r = _results([v, v], cases=('scale',))
    rows = {row[1]: row for row in table.table_rows(r)}
    assert rows['K=2: a core per gyro / split, aggregate'][2] == '1.25'
    assert rows['K=2 split, CPU time per loop sample [us]'][2] == '500'   # SCALE_ROWS' own
    text = ' '.join(report._scale_finding(r, r.medians()))
    assert 'At K = 2, a core per gyro gives x1.25 the aggregate of the split layout' in text
    assert 'spends x1.25 the CPU per loop sample (500 against 400 us' in text
    one = {k: x for k, x in v.items() if 'split' not in k}     # no split run: nothing said
    assert 'split layout' not in ' '.join(report._scale_finding(r, one))


def test_the_graph_is_held_against_the_mean_of_the_tuned_ping_pongs_around_it():
    from mems_gyro_bench.session import hold_against_bracket
    v = {'graph': 3300.0, 'pingpong_tuned': 4300.0, 'graph/pingpong_tuned': 3300.0 / 4300.0}
    hold_against_bracket(v, 3100.0)             # the machine slowed down during the graph
    assert v['graph/pingpong_tuned'] == pytest.approx(3300.0 / 3700.0)
    assert v['pingpong_tuned_after/before'] == pytest.approx(3100.0 / 4300.0)
    assert v['pingpong_tuned'] == 4300.0 and v['pingpong_tuned_after'] == 3100.0
    rows = {row[1]: row for row in table.table_rows(_results([v], cases=('graph',)))}
    assert rows['graph / tuned ping-pong (the mean of its runs just before and just after '
                'the graph)'][2] == '0.892'


def test_a_case_whose_process_dies_runs_once_more_and_the_report_says_so(tmp_path, monkeypatch):
    from mems_gyro_bench import report, scale_case, session
    calls = []

    def measure(v, params, duration_s, ks, logs, ncpu, commands, say):
        calls.append(logs)
        if len(calls) == 1:
            v['scale_1'] = 1.0     # a figure of the failed run, which the second must replace
            raise RuntimeError("graph processes failed or timed out: {'g0.plant': -11}\n"
                               'g0.plant: Fatal Python error: Segmentation fault')
        v['scale_1'] = 3000.0

    monkeypatch.setattr(scale_case, 'measure', measure)
    run = session.BenchRun('p.yaml', 'p.yaml', config.QUICK, str(tmp_path), ['scale'], [],
                           say=lambda text: None)
    v = run.run_round(0, None, None)
    assert v['scale_1'] == 3000.0
    assert calls == [str(tmp_path / 'round0'), str(tmp_path / 'round0' / 'retry')]
    assert run.results.extra['retries'] == [
        {'round': 1, 'case': 'scale',
         'error': "graph processes failed or timed out: {'g0.plant': -11}"}]
    run.results.rounds.append(v)
    (note,) = [n for n in report.findings(run.results) if n.startswith('Retried once')]
    assert "round 1, scale: graph processes failed or timed out: {'g0.plant': -11}" in note
    # a case that fails again is no chance start-up fault: the run stops
    calls.clear()

    def always_fails(v, params, duration_s, ks, logs, ncpu, commands, say):
        calls.append(logs)
        raise RuntimeError('graph processes failed or timed out: {}')

    monkeypatch.setattr(scale_case, 'measure', always_fails)
    with pytest.raises(RuntimeError, match='timed out'):
        run.run_round(1, None, None)
    assert len(calls) == 2 and len(run.results.extra['retries']) == 2


def test_the_cpu_finding_holds_the_loop_pair_against_the_ping_pong_on_its_core():
    from mems_gyro_bench import report
    m = {'graph_cpu_us_per_sample': 160.0, 'pingpong_tuned_cpu_us': 108.0,
         'composed_cpu_us_per_sample': 40.0, 'graph_cores_busy': 1.16,
         'graph/pingpong_tuned': 0.79, 'graph_pair_cpu_us_per_sample': 135.0,
         'graph_pair_cpu/pingpong_tuned_cpu': 1.25}
    (note,) = report._cpu_finding(m)
    assert ('The loop pair alone used 135 us per loop sample on its core, 1.25 x the tuned '
            "ping-pong's CPU per round trip") in note
    assert 'bounds graph / tuned ping-pong near 1 / 1.25 = 0.80 (measured 0.79).' in note
    del m['graph_pair_cpu_us_per_sample']
    assert 'The loop pair alone' not in report._cpu_finding(m)[0]


def test_the_recording_finding_names_the_loop_pairs_cpu_when_the_rate_misses():
    from mems_gyro_bench import record_case
    m = {'recorded/graph': 0.741, 'recorder_cpu_us_per_sample': 36.0,
         'recorded_pair_cpu_us_per_sample': 122.0, 'graph_pair_cpu_us_per_sample': 90.0,
         'recorded_messages_per_sample': 2.16}
    (note,) = record_case.findings(m)
    assert note.startswith('Recording: 0.741 x the unrecorded rate. The recorder used 36 us')
    assert ('The loop pair used 122 us per loop sample recorded, against 90 unrecorded (+32 us, '
            '14.8 us per recorded message)') in note
    assert 'near 90 / 122 = 0.74: what recording costs the loop is the work the writers do' in note
    # a rate well below the pair's bound, the cores taking turns: the loop waited besides
    m.update({'recorded/graph': 0.516, 'recorded_cores_busy': 1.03})
    (waited,) = record_case.findings(m)
    assert ('near 90 / 122 = 0.74, but it measured 0.52, with the graph and the recorder keeping '
            '1.03 cores busy: the loop also waited') in waited and 'writers' not in waited
    # a pair that did not grow enough to explain the miss is not blamed
    m.update({'recorded/graph': 0.741, 'recorded_pair_cpu_us_per_sample': 100.0})
    assert note not in record_case.findings(m) and 'writers' not in record_case.findings(m)[0]
    # without the pair's figure (a report of an earlier run), the recorder's sentence alone
    del m['recorded_pair_cpu_us_per_sample']
    assert 'loop pair used' not in record_case.findings(m)[0]
    m['recorded/graph'] = 0.76
    assert record_case.findings(m) == []


def test_the_machine_probe_runs_on_each_core_in_turn_and_gives_the_thread_its_cores_back(
        monkeypatch):
    from mems_gyro_bench import machine_speed
    was = os.sched_getaffinity(0)
    real_loop = machine_speed.workload_ms
    pins, times = [], iter([40.0, 60.0])
    real = os.sched_setaffinity
    monkeypatch.setattr(machine_speed.os, 'sched_setaffinity',
                        lambda pid, cpus: (pins.append(set(cpus)), real(pid, cpus)))
    monkeypatch.setattr(machine_speed, 'workload_ms',
                        lambda work: (pins.append(('ran', work)), next(times))[1])
    cpus = sorted(was)[:2]
    assert machine_speed.probe(cpus, work=1000) == pytest.approx(
        (40.0 + 60.0) / 2 if len(cpus) == 2 else 40.0)
    expected = []
    for cpu in cpus:
        expected += [{cpu}, ('ran', 1000)]
    assert pins == expected + [was]
    assert os.sched_getaffinity(0) == was
    assert real_loop(1000) > 0.0      # the real loop, on the real clock


def test_a_round_that_saw_the_machine_change_speed_says_how_far_and_between_which_cases():
    from mems_gyro_bench import machine_speed
    steady = {'machine_ms_before_graph': 40.0, 'machine_ms_before_record': 42.0,
              'machine_ms_before_end': 41.0}
    moved = {'machine_ms_before_graph': 40.0, 'machine_ms_before_record': 80.0,
             'machine_ms_before_end': 50.0}
    for v in (steady, moved):
        machine_speed.round_figures(v, ['graph', 'record', 'scale', 'end'])  # scale: not run
    assert (steady['machine_ms_fastest'], steady['machine_ms_slowest']) == (40.0, 42.0)
    assert moved['machine_spread'] == pytest.approx(2.0)
    assert machine_speed.findings([steady]) == []
    assert machine_speed.findings([steady, moved]) == [
        "The machine's own speed moved within a round: the fixed workload probed before each "
        'case took round 2: 40..80 ms (2.00 x). A ratio of two runs of such a round that misses '
        "its target by less than that spread may be the machine's, not the code's "
        '(`machine_ms_before_<case>` in results.json says which runs it fell between).']
    r = _results([steady, moved], cases=('graph', 'record'))
    rows = {row[1]: row for row in table.table_rows(r)}
    spread_row = rows["slowest / fastest: how far the machine's speed moved"]
    assert spread_row[0] == '- machine' and spread_row[3] == '1.05..2'
    assert any(n.startswith("The machine's own speed moved") for n in report.findings(r))
