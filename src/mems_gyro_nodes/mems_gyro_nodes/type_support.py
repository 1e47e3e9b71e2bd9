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
Every ROS interface's type support loaded before the process's first node exists.

rclpy loads a message's type support (a shared library of C and Fast DDS
code, whose static initialisers run as it loads) the first time an entity
of that type is created.  The first node of a process creates its DDS
participant, whose threads start at once, and then, still inside
``Node.__init__``, loads the type supports of /parameter_events and of the
parameter services.  The one fault this project has seen outside its own
code (RELIABILITY.md, row 83) is a segmentation fault in such a native
thread, in the crowded starts of several gyros; both times it printed a
stack, the main thread was in ``Node.__init__`` loading a type support
library (ParameterEvent, then ServiceEventInfo).  Loading every library the
process will need before ``rclpy.init`` means none is loaded beside the
participant's threads.  If the fault comes again with the main thread
elsewhere, it is not this race.
"""

from __future__ import annotations

import contextlib
import sys
from typing import List


def _interface_classes() -> List[type]:
    """Every generated message and service class of every interface module imported so far."""
    found = []
    for name, module in list(sys.modules.items()):
        parts = name.split('.')
        if len(parts) != 2 or parts[1] not in ('msg', 'srv') or module is None:
            continue
        for attr in dir(module):
            cls = getattr(module, attr, None)
            if isinstance(cls, type) and hasattr(type(cls), '__import_type_support__'):
                found.append(cls)
    return found


def load_type_supports() -> int:
    """
    Load the type support of every interface imported so far and of those every node uses.

    Returns how many classes had theirs loaded.  The node modules import
    their message classes when they are imported, so by the time a node's
    process runs its nodes, every type it publishes or takes is among them.
    """
    # the interfaces rclpy.Node creates for itself: /parameter_events, the parameter services,
    # the type description service, /rosout
    import rclpy.node  # noqa: F401
    import rclpy.parameter_service  # noqa: F401
    import rclpy.type_description_service  # noqa: F401
    from rclpy.type_support import check_for_type_support
    from rcl_interfaces.msg import Log, ParameterEvent  # noqa: F401
    loaded, tried = 0, set()
    while True:     # a service's type support imports its request, response and event's modules
        missing = [c for c in _interface_classes()
                   if c not in tried and getattr(c, '_TYPE_SUPPORT', None) is None]
        if not missing:
            return loaded
        for cls in missing:
            tried.add(cls)
            # one that cannot load is left to fail where it is used, with rclpy's own error
            with contextlib.suppress(Exception):
                check_for_type_support(cls)
                loaded += 1
