"""gyro_composed: scenario, plant, force_balance and adaptive_addon in one process.

The same node classes on one executor: the same topics (introspection and
recording see no difference) and the same messages, bit for bit, as the
four-process graph; faster, because a loop round trip stays in one process.
"""

from __future__ import annotations

from .adaptive_addon_node import AdaptiveAddonNode
from .force_balance_node import ForceBalanceNode
from .plant_node import PlantNode
from .scenario_node import ScenarioNode
from . import runner


def build_graph():
    nodes = [ScenarioNode(), PlantNode(), ForceBalanceNode()]
    if nodes[1].cfg.addon.enabled:
        nodes.append(AdaptiveAddonNode())
    return nodes


def main(args=None) -> int:
    return runner.run(build_graph, args)


if __name__ == '__main__':
    raise SystemExit(main())
