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
``bench`` (``make bench``, ``python -m mems_gyro_bench``): measure, print, write the report.

``--quick``: tiny sizes, one round (a smoke test of the machinery).
``--baseline REV``: also measure revision REV of this repository beside this
code (case 8; built once into ``--baseline-dir``, :mod:`.baseline`).
``--render RESULTS_JSON``: do not measure; rewrite the report from an
earlier run's results. Each case cleans the Fast DDS files it created; at
the end the bench also removes any that a killed run left
(``clean_shm`` of :mod:`mems_gyro_testing`).
"""

from __future__ import annotations

import argparse
from dataclasses import replace
import os
import sys
import time
from typing import List, Optional, Sequence

from mems_gyro_testing import clean_shm, params_file

from . import report
from .baseline import BaselineError, prepare
from .config import ALL_CASES, display_path, FULL_ONLY_CASES, OPTIONAL_CASES, QUICK, Sizes
from .results import Results, stamp
from .session import BenchRun
from .table import print_table


def render(path: str, out: str) -> int:
    """Rewrite the report from a results.json of an earlier run (no measuring)."""
    results = Results.load(path)
    results.extra['rendered'] = stamp(time.time())
    with open(out, 'w', encoding='utf-8') as f:
        f.write(report.markdown(results))
    print(print_table(results))
    print(f'wrote {out} from {path}')
    return 0


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Command line of the bench; at its end, what a killed case left in /dev/shm is removed."""
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        return _bench(argv)
    finally:
        removed = clean_shm.clean()
        if removed:
            print(clean_shm.report(removed, dry_run=False))


def choose_cases(ap: argparse.ArgumentParser, given: Optional[str],
                 baseline: Optional[str], full: bool = False) -> List[str]:
    """
    Choose the cases to run: ``--cases``, else the headline ones (all with ``full``).

    ``baseline`` runs exactly when ``--baseline`` names the code to compare with.
    """
    if given is None:
        cases = [c for c in ALL_CASES if (c not in OPTIONAL_CASES or baseline)
                 and (full or c not in FULL_ONLY_CASES)]
    else:
        cases = [c.strip() for c in given.split(',') if c.strip()]
    unknown = [c for c in cases if c not in ALL_CASES]
    if unknown:
        ap.error(f'unknown case(s) {unknown}; choose from {ALL_CASES}')
    if 'baseline' in cases and not baseline:
        ap.error('case baseline: name the code to compare with, --baseline REV')
    if baseline and 'baseline' not in cases:
        cases.append('baseline')
    return cases


def _bench(argv: Sequence[str]) -> int:
    ap = argparse.ArgumentParser(prog='bench', description=__doc__.split('\n\n')[0])
    ap.add_argument('--params', default=None,
                    help='parameter file (default: config/r1_paper.yaml)')
    ap.add_argument('--out', default='BENCHMARKS.md',
                    help='markdown report to write (default ./BENCHMARKS.md)')
    ap.add_argument('--logs', default='out/bench', help='folder of the node logs and profiles')
    ap.add_argument('--quick', action='store_true',
                    help='tiny sizes, one round (a smoke test of the machinery)')
    ap.add_argument('--repeats', type=int, default=None, help='rounds (default 3)')
    ap.add_argument('--cases', default=None,
                    help='comma-separated subset of ' + ','.join(ALL_CASES) + ' (default: all '
                    'but ' + ','.join(FULL_ONLY_CASES) + '; baseline only with --baseline)')
    ap.add_argument('--full', action='store_true',
                    help='also the long cases (' + ','.join(FULL_ONLY_CASES)
                    + '): make bench-full')
    ap.add_argument('--baseline', metavar='REV', default=None,
                    help='git revision to measure beside this code (case 8), e.g. e4ea0d6')
    ap.add_argument('--baseline-dir', default='out/baseline',
                    help='where the baseline is exported and built (default out/baseline)')
    ap.add_argument('--json', default=None,
                    help='write the raw results as JSON here (default: LOGS/results.json)')
    ap.add_argument('--render', metavar='RESULTS_JSON', default=None,
                    help='do not measure: rewrite --out from the results.json of an earlier run')
    ap.add_argument('--quiet', action='store_true')
    args = ap.parse_args(argv)
    if args.render:
        return render(args.render, args.out)
    sizes = QUICK if args.quick else Sizes()
    if args.repeats:
        sizes = replace(sizes, repeats=args.repeats)
    cases = choose_cases(ap, args.cases, args.baseline, args.full)
    given = args.params or params_file('r1_paper.yaml')
    if not os.path.isfile(given):
        ap.error(f'--params: no such file {given!r}')
    os.makedirs(args.logs, exist_ok=True)
    say = (lambda _text: None) if args.quiet else (lambda text: print(text, flush=True))
    old = None
    if 'baseline' in cases:
        try:
            old = prepare(args.baseline, args.baseline_dir, log=say)
        except BaselineError as exc:
            print(f'bench: error: {exc}', file=sys.stderr)
            return 2
    run = BenchRun(os.path.abspath(given), display_path(given), sizes,
                   os.path.abspath(args.logs), cases, argv, say=say, baseline=old)
    info = run.results.machine
    say(f'bench on {info["nproc"]} cores ({info["cpu_model"]}), params {given}, '
        f'cases {",".join(cases)}')
    results = run.run()
    print(print_table(results))
    with open(args.out, 'w', encoding='utf-8') as f:
        f.write(report.markdown(results))
    print(f'wrote {args.out} ({results.extra["elapsed_s"]:.0f} s)')
    saved = args.json or os.path.join(args.logs, 'results.json')
    results.save(saved)
    print(f'raw results in {saved} (bench --render {saved} rewrites the report from them)')
    return 0
