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

"""
Loop messages that sit in a DDS reader while the executor was never told they arrived.

The EventsExecutor takes a message only when the RMW's new-message callback
says one came; if that event is ever lost, the message stays in the reader
and the lockstep waits for it until ``loop_timeout_s`` ends the run, with
both peers alive and the sample delivered. Once in a CI run here the plant
waited 4 s for a force that force_balance had sent (RELIABILITY.md row 79);
whether an event or the sample itself was lost could not be told after the
fact. A stalled node therefore looks into its own loop readers: whatever it
finds is handed to the subscription's callback, as the executor would have,
counted and logged, so that the next time the cause is on record and the
run goes on. The executor's own later take of an event finds nothing and
does nothing.
"""

from __future__ import annotations

from typing import Callable, Iterable, Tuple


def take_unannounced(readers: Iterable[Tuple[object, Callable[[bytes], None]]],
                     stop: Callable[[], bool] = lambda: False) -> int:
    """
    Take every message waiting in ``readers`` (raw rclpy subscriptions and their callbacks).

    ``stop``: checked after each message (the node failed or finished).
    Returns how many messages were taken.
    """
    n = 0
    for sub, callback in readers:
        while not stop():
            with sub.handle:
                taken = sub.handle.take_message(sub.msg_type, sub.raw)
            if taken is None:
                break
            n += 1
            callback(taken[0])
    return n
