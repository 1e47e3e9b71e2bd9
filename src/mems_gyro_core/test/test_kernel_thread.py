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

"""KernelThread: the sensor's chunks computed one ahead on a worker, the same bits, in order."""

import os
import threading
import time

from mems_gyro_core.kernel_thread import KernelThread
from mems_gyro_core.sensor_loop import SensorLoop
import numpy as np
import pytest


def _cfg(r1_cfg, axes):
    return r1_cfg.with_values({'noise.enabled': True, 'sensor.axes': axes, 'imu.rate_hz': 1000.0,
                               'sensor.duration_s': 0.0, 'triad.mode_mismatch_std': 0.001})


def _concat(chunk_lists):
    chunks = [c for cs in chunk_lists for c in cs]
    return (np.concatenate([c.stamps_ns for c in chunks]),
            np.concatenate([c.angular for c in chunks]))


@pytest.mark.parametrize('axes', [1, 3])
def test_chunks_equal_the_loop_advanced_in_turn(r1_cfg, axes):
    cfg = _cfg(r1_cfg, axes)
    n = 2500        # samples per chunk: 2 ms of R1, two IMU outputs
    target = 20_000_000
    plain = SensorLoop(cfg)
    plain.start(0)
    want = []
    while True:
        k = plain.stream.k
        want.append(plain.advance(target, n))
        if plain.stream.k == k:
            break
    loop = SensorLoop(cfg)
    loop.start(0)
    worker = KernelThread(loop)
    got, asked = [], []

    def more():      # stop after 3 chunks, as the node's tick budget does
        asked.append(loop.stream.k)
        return len(asked) % 3 != 0
    try:
        while loop.stream.k < plain.stream.k:
            for chunks in worker.chunks(target, n, more):
                got.append(chunks)
    finally:
        worker.close()
    ws, wa = _concat(want)
    gs, ga = _concat(got)
    assert len(ws) == 20 and loop.stream.k == plain.stream.k
    np.testing.assert_array_equal(gs, ws)
    np.testing.assert_array_equal(ga.view(np.uint64), wa.view(np.uint64))
    assert len(asked) > 3


class _Stream:
    k = 0


class _FakeLoop:
    """A loop whose chunk ``fail_at`` raises, and whose kernel runs on another thread."""

    def __init__(self, fail_at=None, end=5):
        self.stream, self.fail_at, self.end = _Stream(), fail_at, end
        self.threads = set()

    @property
    def done(self):
        return self.stream.k >= self.end

    def advance(self, target_ns, max_samples, on_kernel=None):
        self.threads.add(threading.get_ident())
        if self.stream.k == self.fail_at:
            raise FloatingPointError('the loop diverged')
        if self.stream.k >= target_ns:
            return []            # nothing to do: no kernel call, no on_kernel
        on_kernel()
        self.stream.k += 1
        return [self.stream.k]


def test_an_error_comes_after_the_chunks_before_it_and_ends_the_iteration():
    loop = _FakeLoop(fail_at=3)
    worker = KernelThread(loop)
    got = []
    with pytest.raises(FloatingPointError, match='diverged'):
        for chunks in worker.chunks(10, 1):
            got.append(chunks)
    worker.close()
    assert got == [[1], [2], [3]]
    assert threading.get_ident() not in loop.threads


def test_a_chunk_without_a_kernel_call_does_not_hang_and_stops_at_the_end():
    loop = _FakeLoop(end=4)
    worker = KernelThread(loop)
    assert list(worker.chunks(2, 1)) == [[1], [2], []]      # the target: no kernel call
    assert list(worker.chunks(10, 1)) == [[3], [4]]         # the end of the run
    worker.close()


def test_a_caller_that_stops_early_waits_for_the_chunk_in_flight():
    loop = _FakeLoop(end=100)
    worker = KernelThread(loop)
    it = worker.chunks(100, 1)
    assert next(it) == [1]       # chunk 2 is computing now
    it.close()                   # waits for it: the loop is not raced afterwards
    assert loop.stream.k == 2 and worker._running is None
    worker.close()


def test_the_worker_runs_on_the_core_it_was_given():
    seen = []

    class Loop(_FakeLoop):

        def advance(self, target_ns, max_samples, on_kernel=None):
            seen.append(os.sched_getaffinity(0))
            return super().advance(target_ns, max_samples, on_kernel)
    worker = KernelThread(Loop(end=2), cpu=0)
    assert list(worker.chunks(10, 1)) == [[1], [2]]
    worker.close()
    assert seen == [{0}, {0}] and os.sched_getaffinity(0) == before_affinity


before_affinity = os.sched_getaffinity(0)


def test_the_busy_fraction_is_the_share_of_the_run_spent_in_chunks():
    class Loop(_FakeLoop):

        def advance(self, target_ns, max_samples, on_kernel=None):
            def kernel():            # the kernel starts, then takes its time
                on_kernel()
                time.sleep(0.02)
            return super().advance(target_ns, max_samples, kernel)
    worker = KernelThread(Loop(end=6))
    assert worker.busy_fraction is None
    for _ in worker.chunks(3, 1):
        time.sleep(0.005)            # publishing overlaps the next chunk: no idle time
    flat_out = worker.busy_fraction
    time.sleep(0.12)                 # the executor between ticks: the worker waits
    list(worker.chunks(6, 1))
    worker.close()
    assert 0.9 < flat_out <= 1.0
    assert worker.busy_ns >= 6 * 20_000_000
    assert 0.3 < worker.busy_fraction < 0.75     # 0.12 s idle in a run of about 0.24 s
