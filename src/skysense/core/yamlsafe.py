"""``yaml.safe_load`` with a budget on what aliases may expand to.

``safe_load`` itself shares aliased nodes, so a "billion laughs" file (ten levels of ten
aliases each) loads in milliseconds; whatever walks the result afterwards (the config
checker, a writer) meets 10^10 items and runs for minutes into gigabytes. A skysense file
never needs more than a few thousand nodes, so the expanded size is counted on the composed
node graph (in time linear in the file) and refused beyond ``MAX_NODES``, and so is an
alias that contains itself.
"""

from __future__ import annotations

from typing import Any

import yaml

from skysense.core.errors import ConfigError

#: the most nodes a YAML document may hold once every alias is expanded
MAX_NODES = 100_000


def _expanded_size(node: yaml.Node, memo: dict[int, int], active: set[int]) -> int:
    key = id(node)
    if key in memo:
        return memo[key]
    if key in active:
        raise ConfigError("a YAML alias refers to the node that contains it (a recursive alias)")
    active.add(key)
    size = 1
    if isinstance(node, yaml.SequenceNode):
        size += sum(_expanded_size(n, memo, active) for n in node.value)
    elif isinstance(node, yaml.MappingNode):
        size += sum(_expanded_size(k, memo, active) + _expanded_size(v, memo, active)
                    for k, v in node.value)
    active.discard(key)
    memo[key] = size
    return size


def safe_load_bounded(text: str, max_nodes: int = MAX_NODES) -> Any:
    """Parse one YAML document like ``yaml.safe_load``, refusing alias bombs.

    Raises:
        ConfigError: the aliases expand to more than ``max_nodes`` nodes, or one is recursive.
        yaml.YAMLError: the text is not valid YAML (as ``safe_load`` raises it).
    """
    loader = yaml.SafeLoader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        size = _expanded_size(node, {}, set())
        if size > max_nodes:
            raise ConfigError(f"YAML aliases expand to {size:,} nodes, more than the "
                              f"{max_nodes:,} allowed (an alias bomb?)")
        return loader.construct_document(node)
    finally:
        loader.dispose()
