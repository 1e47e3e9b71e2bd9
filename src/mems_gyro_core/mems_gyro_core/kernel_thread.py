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
The sensor's loop one chunk ahead of its caller, on a thread of its own.

gyro_sensor publishes one message per output instant, and at 1 kHz the
reliable DDS writes of a chunk take a large share of the time of the kernel
that computed it (issue 9; ``make bench``, case 9, shows both). The
compiled kernel releases the GIL, so while a worker thread computes chunk
i + 1 the caller publishes chunk i: with a second core, the writes no
longer add to the physics' time. Nothing else
changes: the chunks are those :meth:`SensorLoop.advance` gives called in
turn (the same samples, the same numbers), handed over in order, and the
loop's state is touched by the worker alone: the caller reads the loop only
between two chunks, when none is in flight.

The hand-over waits for the kernel to start. A thread that has just been
woken must take the GIL to run, and the caller holds it while it publishes
(rclpy's writes do not release it), and numpy gives it up and takes it back
inside every larger array operation of the Python around the kernel: had the
caller gone on at once, the worker would have waited for the caller's whole
burst of writes, and the two would have run one after the other.
"""

from __future__ import annotations

from concurrent.futures import Future, ThreadPoolExecutor
import os
import threading
import time
from typing import Callable, Iterator, List, Optional

from .sensor_loop import ImuChunk, SensorLoop


def _pin_thread(cpu: int) -> None:
    """Pin the calling thread (not the process) to core ``cpu``; -1 leaves it be."""
    if cpu >= 0 and hasattr(os, 'sched_setaffinity'):
        os.sched_setaffinity(0, {cpu})


class KernelThread:
    """
    :meth:`SensorLoop.advance`, chunk after chunk, on one worker thread.

    ``cpu``: the core of the worker (``sensor.kernel_cpu``), -1: the cores
    of the process. The thread starts with the first chunk and lives until
    :meth:`close`.
    """

    def __init__(self, loop: SensorLoop, cpu: int = -1):
        self.loop = loop
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix='gyro_kernel',
                                        initializer=_pin_thread, initargs=(int(cpu),))
        self._running: Optional[Future] = None
        self._begun = threading.Event()
        self.busy_ns = 0          # the worker's time inside chunks (kernel and its Python)
        self._first_ns: Optional[int] = None
        self._last_ns = 0

    def chunks(self, target_ns: int, max_samples: int,
               more: Callable[[], bool] = lambda: True) -> Iterator[List[ImuChunk]]:
        """
        Yield the IMU samples of each chunk up to ``target_ns``, the next one computing meanwhile.

        Goes on while a chunk moved the loop, the loop is not done and
        ``more()`` (asked before each further chunk starts) says so. What
        the loop raises comes out of the iteration at that chunk, after the
        chunks before it were yielded.
        """
        k = self.loop.stream.k
        self._start(target_ns, max_samples)
        try:
            while self._running is not None:
                done = self._running.result()
                self._running = None
                moved, k = self.loop.stream.k != k, self.loop.stream.k
                if moved and not self.loop.done and more():
                    self._start(target_ns, max_samples)
                yield done
        finally:
            self.wait()

    def _start(self, target_ns: int, max_samples: int) -> None:
        """Start the next chunk; return once its kernel runs (or the chunk ended without one)."""
        self._begun.clear()
        self._running = self._pool.submit(self._advance, target_ns, max_samples)
        self._begun.wait()

    def _advance(self, target_ns: int, max_samples: int) -> List[ImuChunk]:
        t0 = time.perf_counter_ns()
        try:
            return self.loop.advance(target_ns, max_samples, on_kernel=self._begun.set)
        finally:
            self._begun.set()
            end = time.perf_counter_ns()
            self.busy_ns += end - t0
            if self._first_ns is None:
                self._first_ns = t0
            self._last_ns = end

    @property
    def busy_fraction(self) -> Optional[float]:
        """
        Share of the wall time from the first chunk's start to the last one's end spent in chunks.

        The worker waits only for its caller (the hand-over, the executor
        between ticks, a pace or clock to follow), so when the loop runs flat
        out this is the share of the time the physics ran, measured inside
        one process: what the ROS work around the kernel costs it, free of
        the spread between processes' kernel speeds. None before a chunk ran.
        """
        span = self._last_ns - (self._first_ns or 0)
        return None if self._first_ns is None or span <= 0 else self.busy_ns / span

    def wait(self) -> None:
        """Let a chunk in flight finish (a caller that stopped early must not race it)."""
        running, self._running = self._running, None
        if running is not None:
            running.exception()

    def close(self) -> None:
        """End the worker thread, after the chunk in flight if any."""
        self.wait()
        self._pool.shutdown(wait=True)
