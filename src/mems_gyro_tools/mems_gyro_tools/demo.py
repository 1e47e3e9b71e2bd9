"""``make demo``: the four-node graph on the R1 step, and what it estimated.

Starts scenario, plant, force_balance and adaptive_addon as four processes
(the executables ``ros2 run`` starts), watches the estimates with a probe
node that the graph waits for (``wait_for_observers``), and prints
the steady estimate against the truth, the analytic sigma beside the
measured one, and whether the graph equals the reference engine bit for bit.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from typing import Dict, List, Optional, Sequence

import numpy as np

from mems_gyro_core import analysis, engine
from mems_gyro_core.design import build_design
from mems_gyro_core.params import ConfigError, load_config
from mems_gyro_core.units import DEG_PER_RAD

from .graph_launch import GRAPH_NODES, GraphProcesses
from .graph_probe import OUTPUT_TOPICS, OutputProbe


def default_params() -> str:
    here = os.path.abspath(os.path.join(os.path.dirname(__file__), '..', '..', '..', 'config', 'r1_paper.yaml'))
    if os.path.exists(here):
        return here
    try:
        from ament_index_python.packages import get_package_share_directory
        return os.path.join(get_package_share_directory('mems_gyro_nodes'), 'config', 'r1_paper.yaml')
    except Exception:
        return 'config/r1_paper.yaml'


def run_graph(params: str, overrides: Dict, out_dir: str, composed: bool = False,
              progress: Optional[bool] = None, timeout_s: float = 600.0):
    """Run the graph with a probe; returns (probe data, processes, wall seconds)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from mems_gyro_core.progress import Progress

    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    cfg = load_config(params, overrides=overrides)
    d = build_design(cfg)
    ctx = Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node('mems_gyro_demo_probe', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    probe = OutputProbe(node, (OUTPUT_TOPICS if cfg.addon.enabled else OUTPUT_TOPICS[2:]) + ('rate_input',))
    n_outputs = len(probe.data)
    graph = GraphProcesses(os.path.join(out_dir, 'logs'))
    ov = dict(overrides)
    ov['wait_for_observers'] = 1
    t0 = time.monotonic()
    try:
        if composed:
            from .graph_launch import ros_args
            graph.start('gyro_composed', ros_args(params, ov))
        else:
            nodes = GRAPH_NODES if cfg.addon.enabled else GRAPH_NODES[:3]
            graph.start_graph(params, ov, nodes=nodes)
        n = d.timebase.samples_in(cfg.duration_s)
        prog = Progress(n, d.timebase.sample_rate_hz, 'graph', enabled=progress, every=1)
        last_report = 0.0
        while graph.running() and time.monotonic() - t0 < timeout_s:
            ex.spin_once(timeout_sec=0.05)
            now = time.monotonic()
            if now - last_report > 0.25:
                last_report = now
                prog.update(d.timebase.index_from_ns(probe.latest_ns(next(iter(probe.data)))))
        # collect what is still in flight
        end = time.monotonic() + 2.0
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        prog.close()
        wall = time.monotonic() - t0
    finally:
        graph.stop()
        ex.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)
    return cfg, d, probe.data, graph, wall


def summarize(cfg, d, data, wall: float, graph_kind: str) -> Dict:
    an = analysis.analyze(d)
    ref = engine.run(cfg)
    out: Dict = {'params_file': cfg.source, 'graph': graph_kind, 'duration_s': cfg.duration_s,
                 'samples': d.timebase.samples_in(cfg.duration_s), 'wall_s': wall,
                 'drive_frequency_hz': d.scales.drive_frequency_hz, 'sample_rate_hz': d.timebase.sample_rate_hz,
                 'analytic': {'bandwidth_hz': an.bandwidth_hz, 'tau_ms': an.tau_rate_s * 1e3,
                              'psi_deg': an.psi_deg}}
    if cfg.noise.enabled and cfg.addon.enabled:
        out['analytic']['sigma_dps'] = analysis.resolution(d).rate_std_dps
    settle = 6.0 * an.tau_rate_s
    truth = np.array([v for _, v in data.get('rate_input', [])])
    out['true_rate_dps'] = float(truth[-1] * DEG_PER_RAD) if len(truth) else None
    equal = {}
    for topic in data:
        if topic == 'rate_input':
            continue
        arr = np.array(data[topic], dtype=float).reshape(-1, 2)
        t = arr[:, 0] * 1e-9
        v = arr[:, 1]
        steady = v[t >= settle]
        unit = DEG_PER_RAD
        out[topic] = {'messages': int(len(v)),
                      'steady_from_ms': settle * 1e3,
                      'steady_mean_dps': float(steady.mean() * unit) if len(steady) else None,
                      'steady_std_dps': float(steady.std(ddof=1) * unit) if len(steady) > 1 else None,
                      'final_dps': float(v[-1] * unit) if len(v) else None}
        r = ref.streams.get(topic)
        equal[topic] = bool(r is not None and len(r.values) == len(v) and np.array_equal(r.values, v)
                            and np.array_equal(r.stamps_ns, arr[:, 0].astype(np.int64)))
    out['equals_reference_engine'] = equal
    out['reference_engine_samples_per_s'] = ref.samples_per_s
    out['graph_samples_per_s'] = out['samples'] / wall if wall > 0 else None
    return out


def print_summary(s: Dict) -> None:
    print(f"graph ({s['graph']}): {s['samples']} samples = {s['duration_s'] * 1e3:g} ms simulated in "
          f"{s['wall_s']:.1f} s wall")
    truth = s.get('true_rate_dps')
    truth = float('nan') if truth is None else truth
    a = s.get('rate_estimate')
    if a and a['steady_mean_dps'] is not None:
        sig = s['analytic'].get('sigma_dps')
        print(f"adaptive rate estimate after {a['steady_from_ms']:.1f} ms: mean {a['steady_mean_dps']:.3f} deg/s, "
              f"std {a['steady_std_dps']:.3f} deg/s   (true rate {truth:.3f} deg/s"
              + (f", analytic sigma {sig:.3f} deg/s at {s['analytic']['bandwidth_hz']:.1f} Hz)" if sig else ')'))
    elif a:
        print(f"adaptive rate estimate: {a['messages']} messages, none after the settling time "
              f"{a['steady_from_ms']:.1f} ms: run longer (--duration)")
    c = s.get('conventional/rate_estimate')
    if c and c['steady_mean_dps'] is not None:
        print(f"conventional readout: mean {c['steady_mean_dps']:.3f} deg/s")
    eq = s['equals_reference_engine']
    print('graph == reference engine, bit for bit: ' + ', '.join(f'{k}: {"yes" if v else "NO"}' for k, v in eq.items()))


def main(argv: Optional[Sequence[str]] = None) -> int:
    ap = argparse.ArgumentParser(prog='demo', description=__doc__.split('\n\n')[0])
    ap.add_argument('--params', default=default_params())
    ap.add_argument('--out', default='out/demo', help='output folder (summary.json, logs/)')
    ap.add_argument('--duration', type=float, default=0.03, help='simulated seconds (default 0.03)')
    ap.add_argument('--composed', action='store_true', help='one process (gyro_composed) instead of four')
    ap.add_argument('-p', '--param', action='append', default=[], metavar='NAME:=VALUE',
                    help='parameter override, as with --ros-args -p (YAML value)')
    args = ap.parse_args(argv)
    import yaml
    overrides: Dict = {'duration_s': float(args.duration)}
    for item in args.param:
        name, _, value = item.partition(':=')
        overrides[name] = yaml.safe_load(value)
    os.makedirs(args.out, exist_ok=True)
    try:
        cfg, d, data, graph, wall = run_graph(args.params, overrides, args.out, composed=args.composed)
    except ConfigError as exc:
        print(f'demo: {exc}', file=sys.stderr)
        return 2
    bad = graph.failed()
    if bad:
        for p in bad:
            print(f'demo: {p.name} exited with {p.popen.returncode}; its log ({p.log_path}):', file=sys.stderr)
            print(p.output()[-3000:], file=sys.stderr)
        return 1
    s = summarize(cfg, d, data, wall, 'one process' if args.composed else 'four processes')
    path = os.path.join(args.out, 'summary.json')
    with open(path, 'w', encoding='utf-8') as f:
        json.dump(s, f, indent=2)
        f.write('\n')
    print_summary(s)
    print(f'wrote {path}')
    print(f"node logs in {os.path.join(args.out, 'logs')}")
    return 0


if __name__ == '__main__':
    sys.exit(main())
