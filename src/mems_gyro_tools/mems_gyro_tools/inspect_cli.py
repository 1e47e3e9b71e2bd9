"""``inspect``: the ros2cli verbs this project needs, for the pip installation.

ros2cli is not on PyPI. These verbs have the shape and the output of their
``ros2`` counterparts (same layout, so scripts and habits carry over)::

    inspect topic list [-t] [-v] [-c] [-a]
    inspect topic info /t [-v]
    inspect topic echo /t [TYPE] [--once] [-n N] [--field f] [-l L | -f]
    inspect topic hz /t [-w WINDOW] [--sim] [--duration S]
    inspect node list [-a] [-c]
    inspect node info /n [--include-hidden]
    inspect param list /n [--param-prefixes P ...]
    inspect param get /n name [--hide-type]

Common options: ``--spin-time S`` (discovery time before a graph query,
default 2 s), and ``--ros-args ...`` passed to rclpy (e.g. ``-r __ns:=/g1``:
relative topic names are then resolved in that namespace).

``topic hz`` reports the receive rate in wall time every second (ros2cli's
layout) and, with ``--sim``, also the rate in simulated time computed from
the messages' header stamps (exact for a lockstep loop, whatever the wall
rate). The rate logic is :class:`mems_gyro_tools.rate_stats.RateStats`.

Differences from ros2cli: no daemon (every call discovers for
``--spin-time``; DDS discovery on a loaded machine can take seconds, so a
verb naming a topic or node waits up to 5 s more for it to appear, and the
list verbs up to 5 s more until some other node is known and the graph has
not changed for 0.5 s); ``echo`` and ``hz`` accept ``--duration S`` and ``echo``
``-n N`` to stop by themselves; the inspecting node is hidden and creates
no /rosout or /parameter_events endpoints, so it does not show in counts.
Exit status 1 with a message on stderr when a topic/node/parameter is not
found or a service does not answer.
"""

from __future__ import annotations

import contextlib
import argparse
import sys
import time

from . import msg_yaml
from .rate_stats import DEFAULT_WINDOW_SIZE, RateStats, format_rate

DEFAULT_SPIN_TIME = 2.0
#: a verb with a target (a topic, a node) keeps waiting this much longer
#: than --spin-time for the target to be discovered: on a loaded machine
#: DDS discovery of one participant was measured to take up to ~3 s.
EXTRA_DISCOVERY_WAIT = 5.0


# ------------------------------------------------------------ helpers ----

def _session(argv):
    from .graph_query import CliSession

    session = CliSession('mems_gyro_inspect', argv, hidden=True)
    node = session.node
    pub = getattr(node, '_parameter_event_publisher', None)
    if pub is not None:  # keep our own endpoints out of the counts
        with contextlib.suppress(Exception):  # noqa: BLE001 - cosmetic only
            node.destroy_publisher(pub)
            node._parameter_event_publisher = None
    return session


def _expand(node, name: str) -> str:
    from rclpy.expand_topic_name import expand_topic_name

    return expand_topic_name(name, node.get_name(), node.get_namespace())


def _topics(node, include_hidden: bool):
    from .graph_query import is_hidden_name

    return sorted((n, t) for n, t in node.get_topic_names_and_types()
                  if include_hidden or not is_hidden_name(n))


def _wait_for_topic_type(session, topic: str, timeout: float | None):
    """Spin until ``topic`` has a type; return its types ([] on timeout)."""
    from .graph_query import topic_types

    found: list[str] = []

    def ready():
        found[:] = topic_types(session.node, topic)
        return bool(found)

    session.spin_until(ready, timeout)
    return found


def _spin_discover(session, found, spin_time: float) -> bool:
    """Spin at least ``spin_time`` s; wait longer (EXTRA_DISCOVERY_WAIT) while
    ``found()`` is false. Return ``found()``."""
    start = time.monotonic()
    session.spin_until(found, spin_time + EXTRA_DISCOVERY_WAIT)
    left = spin_time - (time.monotonic() - start)
    if left > 0:
        session.spin_for(left)
    return found()


def _graph_signature(node):
    return (tuple(sorted((n, tuple(t)) for n, t in node.get_topic_names_and_types())),
            tuple(sorted(node.get_node_names_and_namespaces())))


def _spin_discover_graph(session, spin_time: float, settle: float = 0.5) -> None:
    """Discovery for the list verbs: spin ``spin_time`` s, then go on (at most
    EXTRA_DISCOVERY_WAIT s) while no other node is known yet or the graph
    changed within the last ``settle`` s."""
    node = session.node
    me = (node.get_name(), node.get_namespace())
    start = time.monotonic()
    session.spin_for(spin_time)
    sig, last_change = _graph_signature(node), time.monotonic()
    while not session.stop:
        now = time.monotonic()
        if now - start >= spin_time + EXTRA_DISCOVERY_WAIT:
            break
        others = any(n != me for n in node.get_node_names_and_namespaces())
        if others and now - last_change >= settle:
            break
        session.spin_once(0.1)
        new = _graph_signature(node)
        if new != sig:
            sig, last_change = new, time.monotonic()


def _stamp_kind(msg_class) -> str | None:
    fields = list(msg_class.get_fields_and_field_types().items())
    if not fields:
        return None
    first_type = fields[0][1]
    if first_type in ('std_msgs/Header', 'std_msgs/msg/Header'):
        return 'header'
    if first_type in ('builtin_interfaces/Time', 'builtin_interfaces/msg/Time'):
        return 'time'
    return None


def _node_names(node, include_hidden: bool) -> list[str]:
    from .graph_query import full_node_name, is_hidden_name

    names = [full_node_name(n, ns) for n, ns in node.get_node_names_and_namespaces()]
    return sorted(n for n in names if include_hidden or not is_hidden_name(n))


# -------------------------------------------------------------- topic ----

def topic_list(session, args) -> int | str:
    _spin_discover_graph(session, args.spin_time)
    node = session.node
    topics = _topics(node, args.include_hidden_topics)
    if args.count_topics:
        print(len(topics))
        return 0
    if args.verbose:
        rows = [(n, t, node.count_publishers(n), node.count_subscribers(n)) for n, t in topics]
        for is_pub in (True, False):
            lines = [('Published' if is_pub else 'Subscribed') + ' topics:']
            for name, types, pubs, subs in rows:
                count = pubs if is_pub else subs
                if count:
                    what = 'publisher' if is_pub else 'subscriber'
                    lines.append(f' * {name} [{", ".join(types)}] {count} {what}'
                                 + ('s' if count > 1 else ''))
            print('\n'.join(lines) + '\n')
        return 0
    for name, types in topics:
        print(f'{name} [{", ".join(types)}]' if args.show_types else name)
    return 0


def topic_info(session, args) -> int | str:
    node = session.node
    topic = _expand(node, args.topic_name)
    _spin_discover(session, lambda: bool(dict(node.get_topic_names_and_types()).get(topic)),
                   args.spin_time)
    types = dict(node.get_topic_names_and_types()).get(topic)
    if not types:
        return f"Unknown topic '{topic}'"
    end = '\n\n' if args.verbose else '\n'
    print('Type: %s' % (types[0] if len(types) == 1 else types), end=end)
    print('Publisher count: %d' % node.count_publishers(topic), end=end)
    if args.verbose:
        for info in node.get_publishers_info_by_topic(topic):
            print(str(info), end=end)
    print('Subscription count: %d' % node.count_subscribers(topic), end=end)
    if args.verbose:
        for info in node.get_subscriptions_info_by_topic(topic):
            print(str(info), end=end)
    return 0


def _subscribe_adapted(session, topic: str, msg_class, callback, *, raw: bool,
                       depth: int):
    """Subscribe with a QoS matching the discovered publishers (ros2cli rule)."""
    from .graph_query import adapted_qos

    infos = session.node.get_publishers_info_by_topic(topic)
    qos = adapted_qos(infos, keep_all=False, depth=depth)
    return session.node.create_subscription(msg_class, topic, callback, qos, raw=raw)


def _resolve_type(session, topic: str, given: str | None):
    from .graph_query import import_type

    if given:
        return import_type(given)
    types = _wait_for_topic_type(session, topic, None)
    if not types:
        return None
    if len(types) > 1:
        raise RuntimeError(f"Cannot use topic '{topic}': more than one type: {types}")
    return import_type(types[0])


def topic_echo(session, args) -> int | str:
    node = session.node
    topic = _expand(node, args.topic_name)
    msg_class = _resolve_type(session, topic, args.message_type)
    if msg_class is None:
        return 0  # interrupted while waiting for the topic
    limit = 1 if args.once else args.times
    truncate = None if args.full_length else args.truncate_length
    state = {'n': 0}

    def callback(msg):
        if limit is not None and state['n'] >= limit:
            return
        if args.field:
            text = msg_yaml.value_to_yaml(msg_yaml.get_field(msg, args.field), truncate)
        else:
            text = msg_yaml.message_to_yaml(msg, truncate)
        sys.stdout.write(text + '---\n')
        sys.stdout.flush()
        state['n'] += 1

    if args.field:  # fail early on a bad field name
        msg_yaml.get_field(msg_class(), args.field)
    _subscribe_adapted(session, topic, msg_class, callback, raw=False, depth=100)
    end = None if args.duration is None else time.monotonic() + args.duration
    session.spin_until(lambda: (limit is not None and state['n'] >= limit)
                       or (end is not None and time.monotonic() >= end), None)
    return 0


def topic_hz(session, args) -> int | str:
    from .bag_io import StampExtractor

    node = session.node
    topic = _expand(node, args.topic_name)
    msg_class = _resolve_type(session, topic, None)
    if msg_class is None:
        return 0
    wall = RateStats(args.window_size)
    sim = RateStats(args.window_size) if args.sim else None
    if sim is not None and _stamp_kind(msg_class) is None:
        print(f"WARNING: {topic} has no header stamp: no simulated-time rate",
              file=sys.stderr)
        sim = None
    now_ns = time.monotonic_ns
    stamp_of = StampExtractor.stamp_ns

    def callback(data):
        wall.add(now_ns())
        if sim is not None:
            ts = stamp_of(data)
            if ts is not None:
                sim.add(ts)

    _subscribe_adapted(session, topic, msg_class, callback, raw=True, depth=1000)
    start = time.monotonic()
    next_report = start + args.report_period
    last_count = -1
    while not session.stop:
        now = time.monotonic()
        if args.duration is not None and now - start >= args.duration:
            break
        if now >= next_report:
            next_report += args.report_period
            if wall.count != last_count:
                last_count = wall.count
                res = wall.stats()
                if res is not None:
                    print(format_rate(res))
                if sim is not None:
                    res = sim.stats()
                    if res is not None:
                        print(format_rate(res, label='simulated rate (header stamps)',
                                          delta_digits=9, std_digits=9))
                sys.stdout.flush()
        session.spin_once(min(0.05, max(0.0, next_report - time.monotonic())) or 0.001)
    return 0


# --------------------------------------------------------------- node ----

def node_list(session, args) -> int | str:
    _spin_discover_graph(session, args.spin_time)
    names = _node_names(session.node, args.all)
    if args.count_nodes:
        print(len(names))
    else:
        for name in names:
            print(name)
    return 0


def _find_node(session, full_name: str, spin_time: float) -> bool:
    from .graph_query import full_node_name

    def present():
        return full_name in {full_node_name(n, ns) for n, ns in
                             session.node.get_node_names_and_namespaces()}

    return _spin_discover(session, present, spin_time)


def node_info(session, args) -> int | str:
    from .graph_query import is_hidden_name, split_full_node_name

    full = args.node_name if args.node_name.startswith('/') else '/' + args.node_name
    if not _find_node(session, full, args.spin_time):
        return f"Unable to find node '{full}'"
    node = session.node
    name, ns = split_full_node_name(full)

    def show(title, items):
        print(f'  {title}:')
        for n, types in sorted(items):
            if args.include_hidden or not is_hidden_name(n):
                print(f'    {n}: {", ".join(types)}')

    print(full)
    show('Subscribers', node.get_subscriber_names_and_types_by_node(name, ns))
    show('Publishers', node.get_publisher_names_and_types_by_node(name, ns))
    show('Service Servers', node.get_service_names_and_types_by_node(name, ns))
    show('Service Clients', node.get_client_names_and_types_by_node(name, ns))
    with contextlib.suppress(Exception):  # noqa: BLE001 - rcl_action missing in a minimal install
        from rclpy.action.graph import (
            get_action_client_names_and_types_by_node,
            get_action_server_names_and_types_by_node,
        )
        show('Action Servers', get_action_server_names_and_types_by_node(node, name, ns))
        show('Action Clients', get_action_client_names_and_types_by_node(node, name, ns))
    return 0


# -------------------------------------------------------------- param ----

def _call_param_service(session, node_name: str, srv_suffix: str, srv_type, request,
                        timeout: float):
    service = f'{node_name}/{srv_suffix}'
    client = session.node.create_client(srv_type, service)
    try:
        if not session.spin_until(client.service_is_ready, timeout):
            raise RuntimeError(f"service '{service}' not available "
                               '(is the node running with parameter services?)')
        future = client.call_async(request)
        if not session.wait_future(future, timeout):
            raise RuntimeError(f"no response from '{service}' within {timeout} s")
        if future.exception() is not None:
            raise RuntimeError(f"'{service}' failed: {future.exception()}")
        return future.result()
    finally:
        session.node.destroy_client(client)


def param_list(session, args) -> int | str:
    from rcl_interfaces.srv import ListParameters

    full = args.node_name if args.node_name.startswith('/') else '/' + args.node_name
    if not _find_node(session, full, args.spin_time):
        return 'Node not found'
    request = ListParameters.Request()
    request.prefixes = list(args.param_prefixes)
    response = _call_param_service(session, full, 'list_parameters', ListParameters,
                                   request, args.timeout)
    for name in sorted(response.result.names):
        print(f'  {name}')
    return 0


_PARAM_LABELS = {
    1: ('Boolean value is:', 'bool_value'),
    2: ('Integer value is:', 'integer_value'),
    3: ('Double value is:', 'double_value'),
    4: ('String value is:', 'string_value'),
    5: ('Byte values are:', 'byte_array_value'),
    6: ('Boolean values are:', 'bool_array_value'),
    7: ('Integer values are:', 'integer_array_value'),
    8: ('Double values are:', 'double_array_value'),
    9: ('String values are:', 'string_array_value'),
}


def param_get(session, args) -> int | str:
    from rcl_interfaces.srv import GetParameters

    full = args.node_name if args.node_name.startswith('/') else '/' + args.node_name
    if not _find_node(session, full, args.spin_time):
        return 'Node not found'
    request = GetParameters.Request()
    request.names = [args.parameter_name]
    response = _call_param_service(session, full, 'get_parameters', GetParameters,
                                   request, args.timeout)
    if not response.values:
        return 'Parameter not set'
    pvalue = response.values[0]
    if pvalue.type == 0:
        return 'Parameter not set.'
    if pvalue.type not in _PARAM_LABELS:
        return f"Unknown parameter type '{pvalue.type}'"
    label, attr = _PARAM_LABELS[pvalue.type]
    value = getattr(pvalue, attr)
    if pvalue.type >= 5:
        value = list(value)
    print(value if args.hide_type else f'{label} {value}')
    return 0


# ---------------------------------------------------------------- CLI ----

def _positive_int(text: str) -> int:
    value = int(text)
    if value <= 0:
        raise argparse.ArgumentTypeError('value must be a positive integer')
    return value


def build_parser() -> argparse.ArgumentParser:
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument('--spin-time', type=float, default=DEFAULT_SPIN_TIME, metavar='S',
                        help='discovery time before a graph query (default %(default)s s)')

    parser = argparse.ArgumentParser(
        prog='inspect', description='ros2 topic/node/param for the pip installation')
    groups = parser.add_subparsers(dest='group', metavar='{topic,node,param}')
    groups.required = True

    topic = groups.add_parser('topic', help='topics').add_subparsers(dest='verb')
    topic.required = True
    p = topic.add_parser('list', parents=[common], help='list topics')
    p.add_argument('-t', '--show-types', action='store_true')
    p.add_argument('-c', '--count-topics', action='store_true')
    p.add_argument('-a', '--all', '--include-hidden-topics', dest='include_hidden_topics',
                   action='store_true')
    p.add_argument('-v', '--verbose', action='store_true',
                   help='publisher and subscriber counts per topic')
    p.set_defaults(func=topic_list)

    p = topic.add_parser('info', parents=[common], help='type, counts, endpoints, QoS')
    p.add_argument('topic_name')
    p.add_argument('-v', '--verbose', action='store_true',
                   help="each endpoint's node, type hash, GID and QoS")
    p.set_defaults(func=topic_info)

    p = topic.add_parser('echo', parents=[common], help='print messages as YAML')
    p.add_argument('topic_name')
    p.add_argument('message_type', nargs='?', help='e.g. geometry_msgs/msg/PointStamped')
    p.add_argument('--once', action='store_true', help='print one message and exit')
    p.add_argument('-n', '--times', type=_positive_int, metavar='N',
                   help='print N messages and exit')
    p.add_argument('--field', metavar='FIELD', help='only this field, e.g. point.x')
    p.add_argument('-l', '--truncate-length', type=int,
                   default=msg_yaml.DEFAULT_TRUNCATE_LENGTH)
    p.add_argument('-f', '--full-length', action='store_true')
    p.add_argument('--duration', type=float, metavar='S', help='exit after S wall seconds')
    p.set_defaults(func=topic_echo)

    p = topic.add_parser('hz', parents=[common], help='receive rate (wall and simulated)')
    p.add_argument('topic_name')
    p.add_argument('-w', '--window', dest='window_size', type=_positive_int,
                   default=DEFAULT_WINDOW_SIZE, metavar='WINDOW',
                   help='window size in messages (default %(default)s)')
    p.add_argument('--sim', action='store_true',
                   help='also the rate in simulated time, from header stamps')
    p.add_argument('--duration', type=float, metavar='S', help='exit after S wall seconds')
    p.add_argument('--report-period', type=float, default=1.0, help=argparse.SUPPRESS)
    p.set_defaults(func=topic_hz)

    node = groups.add_parser('node', help='nodes').add_subparsers(dest='verb')
    node.required = True
    p = node.add_parser('list', parents=[common], help='list nodes')
    p.add_argument('-a', '--all', action='store_true', help='include hidden nodes')
    p.add_argument('-c', '--count-nodes', action='store_true')
    p.set_defaults(func=node_list)
    p = node.add_parser('info', parents=[common], help="a node's endpoints")
    p.add_argument('node_name')
    p.add_argument('--include-hidden', action='store_true')
    p.set_defaults(func=node_info)

    param = groups.add_parser('param', help='parameters').add_subparsers(dest='verb')
    param.required = True
    p = param.add_parser('list', parents=[common], help="a node's parameter names")
    p.add_argument('node_name')
    p.add_argument('--param-prefixes', nargs='+', default=[])
    p.add_argument('--timeout', type=float, default=5.0, help='service timeout (s)')
    p.set_defaults(func=param_list)
    p = param.add_parser('get', parents=[common], help='one parameter value')
    p.add_argument('node_name')
    p.add_argument('parameter_name')
    p.add_argument('--hide-type', action='store_true')
    p.add_argument('--timeout', type=float, default=5.0, help='service timeout (s)')
    p.set_defaults(func=param_get)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv if argv is None else argv)
    from rclpy.utilities import remove_ros_args

    parser = build_parser()
    args = parser.parse_args(remove_ros_args(argv)[1:])  # usage errors before rclpy
    session = _session(argv)
    try:
        result = args.func(session, args)
    except (RuntimeError, AttributeError, ImportError, ValueError) as exc:
        result = str(exc)
    finally:
        session.close()
    if isinstance(result, str):
        print(result, file=sys.stderr)
        return 1
    return int(result or 0)


if __name__ == '__main__':
    sys.exit(main())
