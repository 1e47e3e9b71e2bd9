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
How the compiled runners are compiled: numba, without fastmath, in one place.

Bit-equality with the plain step objects rests on these options: no
fastmath (LLVM neither reassociates nor contracts ``a * b + c`` into a fused
multiply-add), ``error_model='numpy'`` (division by zero gives inf, as in
numpy, with no Python-exception branches), ``nogil`` (ensemble threads run
at once).  ``jit_inline`` compiles a :mod:`mems_gyro_core.loop_math` function
so that numba inlines it into the kernel at the IR level: the kernel runs
the same operations in the same order as the step objects.

A kernel's on-disk cache (``jit_kernel``) is stamped with the sources of
every module it can inline, not only the file that defines it: numba's own
stamp covers the defining file alone (numba 0.68.1: a hash of its bytes;
0.58, Ubuntu 24.04's: its mtime and size), so an edit to ``loop_math`` or ``normals``
left ``kernel``'s cached machine code loaded as if current.  The stamp here
adds a SHA-256 over the ``.py`` files of this package and of the defining
module's top-level package (``mems_gyro_bench``'s kernels inline
``normals``), hashed once per process.  That takes numba's private caching
classes (``numba.core.caching``): numba offers no public hook for the stamp
(``NUMBA_CACHE_LOCATOR_CLASSES`` replaces the locators of every cached
function in the process).  A numba without them fails at import, naming its
version, rather than caching kernels that can go stale.
"""

from __future__ import annotations

import functools
import hashlib
from pathlib import Path
import sys

try:  # numba is pinned in requirements.txt; without it the engines fall back to plain Python
    import numba
    from numba import njit, types
    from numba.extending import intrinsic
    HAVE_NUMBA = True
except ImportError:  # pragma: no cover
    HAVE_NUMBA = False
    types = None

    def njit(*args, **kwargs):
        if args and callable(args[0]):
            return args[0]
        return lambda f: f

    def intrinsic(f):
        return f

if HAVE_NUMBA:
    try:  # the private names the stamp rests on (see the module docstring)
        from numba.core.caching import CompileResultCacheImpl, FunctionCache
        from numba.core.dispatcher import Dispatcher
        _NUMBA_LOCATORS = tuple(CompileResultCacheImpl._locator_classes)
        if not (hasattr(FunctionCache, '_impl_class') and _NUMBA_LOCATORS and all(
                hasattr(c, 'get_source_stamp') for c in _NUMBA_LOCATORS)):
            raise AttributeError('FunctionCache._impl_class or a locator.get_source_stamp')
    except (ImportError, AttributeError) as exc:
        raise ImportError(
            f'mems_gyro_core.jit: numba {numba.__version__} lacks the private caching API '
            f'that jit_kernel extends ({exc}); written against numba 0.68.1 '
            '(numba.core.caching: CompileResultCacheImpl._locator_classes, FunctionCache; '
            'numba.core.dispatcher.Dispatcher._cache)') from exc

PACKAGE_DIR = Path(__file__).resolve().parent


@functools.lru_cache(maxsize=None)
def sources_hash(directory: str) -> str:
    """SHA-256 over the relative names and bytes of every .py file under ``directory``."""
    root = Path(directory)
    h = hashlib.sha256()
    for f in sorted(root.rglob('*.py')):
        h.update(f.relative_to(root).as_posix().encode() + b'\0')
        h.update(f.read_bytes() + b'\0')
    return h.hexdigest()


def stamped_dirs(py_func) -> tuple:
    """
    Return the directories whose sources stamp ``py_func``'s cached kernel.

    This package's, and the packages of the top-level package that defines
    ``py_func`` (none for a module outside a package).
    """
    dirs = {str(PACKAGE_DIR)}
    top = sys.modules.get((py_func.__module__ or '').partition('.')[0])
    dirs.update(str(Path(d).resolve()) for d in getattr(top, '__path__', ()))
    return tuple(sorted(dirs))


def jit_inline(f):
    """``f`` compiled to be inlined into the kernels (the plain ``f`` stays what it is)."""
    return njit(inline='always', error_model='numpy')(f)


if HAVE_NUMBA:
    class _SourcesStamp:
        """A numba cache locator whose stamp adds the hashes of ``stamped_dirs``."""

        sources = None     # set by _KernelCacheImpl before numba asks for the stamp
        stamp_taken = False

        def get_source_stamp(self):
            if self.sources is None:
                raise RuntimeError('jit_kernel: a cache stamp asked before its sources were set')
            self.stamp_taken = True
            return super().get_source_stamp(), self.sources

    class _KernelCacheImpl(CompileResultCacheImpl):
        """numba's own locators, in numba's order, each stamped with the sources."""

        _locator_classes = [type(c.__name__, (_SourcesStamp, c), {}) for c in _NUMBA_LOCATORS]

        def __init__(self, py_func):
            super().__init__(py_func)
            if not isinstance(self.locator, _SourcesStamp):
                raise RuntimeError(
                    f'jit_kernel: numba picked the cache locator {type(self.locator).__name__} '
                    '(NUMBA_CACHE_LOCATOR_CLASSES?), whose stamp does not cover the inlined '
                    'modules; unset NUMBA_CACHE_LOCATOR_CLASSES')
            self.locator.sources = tuple(sources_hash(d) for d in stamped_dirs(py_func))

    class _KernelCache(FunctionCache):
        """numba's FunctionCache (what cache=True installs) with the stamped locators."""

        _impl_class = _KernelCacheImpl

        def __init__(self, py_func):
            super().__init__(py_func)
            if not self._impl.locator.stamp_taken:
                raise RuntimeError(f'jit_kernel: numba {numba.__version__} no longer stamps '
                                   'its cache index with get_source_stamp()')

    def jit_kernel(f):
        """
        Compile a kernel: cached on disk, releases the GIL, numpy's error model, no fastmath.

        The cache is numba's ``cache=True`` (``Dispatcher.enable_caching``
        sets ``_cache`` to a ``FunctionCache``, nothing else) with a stamp
        that also covers the modules the kernel inlines.
        """
        disp = njit(nogil=True, error_model='numpy')(f)
        if not isinstance(disp, Dispatcher):    # NUMBA_DISABLE_JIT=1: the plain function
            return disp
        if not hasattr(disp, '_cache'):
            raise RuntimeError(f'jit_kernel: numba {numba.__version__} has no Dispatcher._cache')
        disp._cache = _KernelCache(disp.py_func)
        return disp
else:  # pragma: no cover
    def jit_kernel(f):
        """Without numba, the plain Python function."""
        return f
