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
jit_kernel's cached kernels follow the modules they inline, not only the file defining them.

numba stamps a cached kernel with its defining file alone, so a kernel
compiled from an older loop_math or normals would load as if current.  Each
run below is a fresh interpreter with NUMBA_CACHE_DIR in tmp_path; beside
every jit_kernel sits the same kernel under numba's plain ``cache=True``,
which keeps the stale result: the scenario does tell the two apart.  Only
small kernels are compiled here: kernel.py's take minutes on a slow machine.
"""

import json
import os
from pathlib import Path
import shutil
import subprocess
import sys
import textwrap

import mems_gyro_core
from mems_gyro_core import jit
import pytest

pytestmark = pytest.mark.skipif(not jit.HAVE_NUMBA, reason='numba not installed')

# argv: a directory put first on sys.path, then JSON [[module, name, args], ...]; prints
# JSON {name: [result, cache hits, cache misses]} and the mems_gyro_core it imported.
RUN = textwrap.dedent("""
    import importlib, json, sys
    sys.path.insert(0, sys.argv[1])
    out = {}
    for mod, name, args in json.loads(sys.argv[2]):
        disp = getattr(importlib.import_module(mod), name)
        value = float(disp(*args))
        st = disp.stats
        out[name] = [value, sum(st.cache_hits.values()), sum(st.cache_misses.values())]
    import mems_gyro_core
    out['core'] = mems_gyro_core.__file__
    print(json.dumps(out))
""")

CONSTS = textwrap.dedent("""
    from mems_gyro_core.jit import jit_inline

    GAIN = {gain}


    @jit_inline
    def scaled(x):
        return GAIN * x
""")

KERNELS = textwrap.dedent("""
    from mems_gyro_core.jit import jit_kernel
    from numba import njit
    from {consts} import scaled


    @jit_kernel
    def stamped(x):
        return scaled(x) + 1.0


    @njit(cache=True, nogil=True, error_model='numpy')
    def plain(x):
        return scaled(x) + 1.0
""")


def _env(tmp_path, **extra):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / 'numba_cache'),
               PYTHONDONTWRITEBYTECODE='1', **extra)
    for name in ('NUMBA_CACHE_LOCATOR_CLASSES', 'NUMBA_DISABLE_JIT'):
        if name not in extra:
            env.pop(name, None)
    return env


def _run(tmp_path, root, calls):
    proc = subprocess.run([sys.executable, '-c', RUN, str(root), json.dumps(calls)],
                          env=_env(tmp_path), capture_output=True, text=True, timeout=280)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.splitlines()[-1])


def _installed_core_copy(root: Path) -> Path:
    core = root / 'mems_gyro_core'
    shutil.copytree(Path(mems_gyro_core.__file__).parent, core,
                    ignore=shutil.ignore_patterns('__pycache__'))
    return core


def _own_package(root: Path):
    """Lay out a kernel in its own package, inlining a sibling (kernel.py and loop_math)."""
    (root / 'tpkg').mkdir()
    (root / 'tpkg' / '__init__.py').write_text('')
    (root / 'tpkg' / 'kern.py').write_text(KERNELS.format(consts='tpkg.consts'))
    return root / 'tpkg' / 'consts.py', root / 'tpkg' / 'kern.py', 'tpkg.kern'


def _core_module(root: Path):
    """Lay out a kernel outside any package, inlining a module of a mems_gyro_core copy."""
    core = _installed_core_copy(root)
    (root / 'bench_kern.py').write_text(KERNELS.format(consts='mems_gyro_core.probe_consts'))
    return core / 'probe_consts.py', root / 'bench_kern.py', 'bench_kern'


@pytest.mark.parametrize('layout', [_own_package, _core_module],
                         ids=['sibling_in_own_package', 'module_of_mems_gyro_core'])
def test_an_edit_to_an_inlined_module_recompiles_the_kernel(tmp_path, layout):
    root = tmp_path / 'src'
    root.mkdir()
    consts, kern, mod = layout(root)
    consts.write_text(CONSTS.format(gain='2.0'))
    calls = [[mod, 'stamped', [3.0]], [mod, 'plain', [3.0]]]

    first = _run(tmp_path, root, calls)
    assert first['core'].startswith(str(root)) == (layout is _core_module)
    assert first['stamped'] == first['plain'] == [7.0, 0, 1]     # compiled
    second = _run(tmp_path, root, calls)
    assert second['stamped'] == second['plain'] == [7.0, 1, 0]   # from the disk cache

    before = kern.stat()
    consts.write_text(CONSTS.format(gain='5.0'))    # only the inlined module changes
    os.utime(kern, ns=(before.st_atime_ns, before.st_mtime_ns))
    assert (kern.stat().st_mtime_ns, kern.stat().st_size) == (before.st_mtime_ns, before.st_size)

    third = _run(tmp_path, root, calls)
    assert third['stamped'] == [16.0, 0, 1]          # recompiled from the edited module
    assert third['plain'] == [7.0, 1, 0]             # numba's own stamp: the old machine code
    fourth = _run(tmp_path, root, calls)
    assert fourth['stamped'] == [16.0, 1, 0]         # and cached again


def test_the_cores_kernels_are_cached_on_disk(tmp_path):
    calls = [['mems_gyro_core.rate_table', '_stamp', [12345, 1e6 / 3]],
             ['mems_gyro_core.rate_table', '_first_at', [7, 1e6 / 3, 5_000_000, 0, 100]]]
    first = _run(tmp_path, tmp_path, calls)
    second = _run(tmp_path, tmp_path, calls)
    for name in ('_stamp', '_first_at'):
        assert first[name][2] == 1 and first[name][1] == 0, first
        assert second[name] == [first[name][0], 1, 0], second
    assert list((tmp_path / 'numba_cache').rglob('rate_table._stamp-*.nbi'))


def test_every_kernel_of_the_core_carries_the_stamp():
    from mems_gyro_core import kernel, rate_table
    from numba.core.dispatcher import Dispatcher
    kernels = [v for m in (kernel, rate_table) for v in vars(m).values()
               if isinstance(v, Dispatcher) and not v.targetoptions.get('inline') == 'always']
    assert len(kernels) >= 5
    for k in kernels:
        assert isinstance(k._cache, jit._KernelCache), k
        assert k.targetoptions['nogil'] and k.targetoptions['error_model'] == 'numpy'
        assert not k.targetoptions.get('fastmath')
        assert k.stats.cache_path == k._cache.cache_path


def test_the_stamp_covers_the_core_and_the_defining_package(tmp_path):
    from mems_gyro_core import kernel
    assert jit.stamped_dirs(kernel.advance_lanes) == (str(jit.PACKAGE_DIR),)
    assert jit.PACKAGE_DIR == Path(mems_gyro_core.__file__).resolve().parent

    def twice(x):       # a function of this test module, which is in no package
        return 2 * x
    assert jit.stamped_dirs(twice) == (str(jit.PACKAGE_DIR),)


def test_the_sources_hash_follows_names_and_contents_not_times(tmp_path):
    digest = jit.sources_hash.__wrapped__     # without the per-process cache
    (tmp_path / 'sub').mkdir()
    (tmp_path / 'a.py').write_text('A = 1\n')
    (tmp_path / 'sub' / 'b.py').write_text('B = 1\n')
    (tmp_path / 'notes.txt').write_text('not a source')
    h0 = digest(str(tmp_path))
    os.utime(tmp_path / 'a.py', (0, 0))
    (tmp_path / 'notes.txt').write_text('still not a source')
    assert digest(str(tmp_path)) == h0
    (tmp_path / 'sub' / 'b.py').write_text('B = 2\n')
    h1 = digest(str(tmp_path))
    assert h1 != h0
    (tmp_path / 'sub' / 'b.py').rename(tmp_path / 'sub' / 'c.py')
    assert digest(str(tmp_path)) != h1
    assert jit.sources_hash(str(tmp_path)) is jit.sources_hash(str(tmp_path))


def _python(tmp_path, code, **env):
    return subprocess.run([sys.executable, '-c', textwrap.dedent(code)], env=_env(tmp_path, **env),
                          capture_output=True, text=True, timeout=120)


def test_a_numba_without_the_private_api_fails_at_import(tmp_path):
    out = _python(tmp_path, """
        import numba.core.caching as caching
        del caching.CacheImpl._locator_classes
        import mems_gyro_core.jit
    """)
    assert out.returncode == 1
    import numba
    assert f'ImportError: mems_gyro_core.jit: numba {numba.__version__} lacks' in out.stderr


def test_locators_chosen_by_the_environment_are_refused(tmp_path):
    import numba.core.config
    if not hasattr(numba.core.config, 'CACHE_LOCATOR_CLASSES'):
        pytest.skip('this numba has no NUMBA_CACHE_LOCATOR_CLASSES')
    (tmp_path / 'identity.py').write_text(
        'from mems_gyro_core.jit import jit_kernel\n\n\n@jit_kernel\ndef f(x):\n    return x\n')
    out = _python(tmp_path, f"""
        import sys
        sys.path.insert(0, {str(tmp_path)!r})
        import identity
    """, NUMBA_CACHE_LOCATOR_CLASSES='InTreeCacheLocator')
    assert out.returncode == 1
    assert 'unset NUMBA_CACHE_LOCATOR_CLASSES' in out.stderr


def test_without_numba_or_with_the_jit_disabled_the_plain_functions_remain(tmp_path):
    check = """
        from mems_gyro_core import jit
        def f(x):
            return x
        assert jit.HAVE_NUMBA is {have}
        assert jit.jit_kernel(f) is f
        assert {have} or jit.jit_inline(f) is f
    """
    out = _python(tmp_path, 'import sys; sys.modules["numba"] = None\n'
                  + textwrap.dedent(check.format(have=False)))
    assert out.returncode == 0, out.stderr
    out = _python(tmp_path, check.format(have=True), NUMBA_DISABLE_JIT='1')
    assert out.returncode == 0, out.stderr
