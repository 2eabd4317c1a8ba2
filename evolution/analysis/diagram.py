"""Network diagrams in the style of the paper's Figures 2, 3, 5, 7 and 8, laid out by Graphviz.

The input units (FB BB FRW BRW BLW FLW, then the two photoreceptors) stand in the left column,
the hidden units in the centre, the four outputs in the right column in their motor pairs (L+ L-,
R+ R-). Excitatory links are solid arrows, inhibitory ones dashed with a bar at the head;
recurrent links and self-links are drawn as they are. ``dot`` does the layout (Debian's
``graphviz``; the ``graphviz`` Python package writes its input); the diagram is written as
``.dot``, ``.svg`` and ``.png``.
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Mapping
from pathlib import Path

import graphviz

from sagabot.evolution.controller.network import (
    EXCITATORY,
    FIRST_HIDDEN,
    FIRST_OUTPUT,
    N_INPUTS,
    Network,
    unit_names,
)
from sagabot.files.atomic import atomic_path, write_text

#: Colours of the two kinds of link and of the three kinds of unit.
EXCITATORY_COLOUR = "#1f5fa8"
INHIBITORY_COLOUR = "#c0392b"
UNIT_FILL = {"input": "#e8eef7", "hidden": "#f4f4f4", "output": "#f7ede8"}
#: Pixels per inch of the PNG.
PNG_DPI = 110
#: Left to right, the title on top; round units of one size.
GRAPH_STYLE = {"rankdir": "LR", "labelloc": "t", "nodesep": "0.25", "ranksep": "1.1"}
NODE_STYLE = {
    "shape": "circle",
    "style": "filled",
    "fontname": "Helvetica",
    "fontsize": "10",
    "width": "0.55",
    "fixedsize": "true",
}


def _label(unit: int, names: tuple[str, ...], original: int | None) -> str:
    number = unit if original is None else original
    return f"{number}\n{names[unit]}" if unit < FIRST_HIDDEN else f"{number}\nH"


def network_graph(
    network: Network, *, title: str = "", original_numbers: Mapping[int, int] | None = None
) -> graphviz.Digraph:
    """The diagram of ``network``; ``original_numbers`` (new unit -> original unit) labels a
    pruned network's units by their numbers in the network it came from."""
    names = unit_names(network.n_units)
    number = dict(original_numbers or {})
    graph = graphviz.Digraph("network", graph_attr=GRAPH_STYLE | {"label": title})
    graph.attr("node", **NODE_STYLE)
    graph.attr("edge", arrowsize="0.6")
    columns = {
        "input": list(range(N_INPUTS)),
        "hidden": list(range(FIRST_HIDDEN, network.n_units)),
        "output": list(range(FIRST_OUTPUT, FIRST_HIDDEN)),
    }
    for kind, units in columns.items():
        with graph.subgraph(name=kind) as column:
            column.attr(rank="same")
            for u in units:
                column.node(f"u{u}", _label(u, names, number.get(u)), fillcolor=UNIT_FILL[kind])
            # Each column in the paper's order, top to bottom.
            for a, b in itertools.pairwise(units):
                column.edge(f"u{a}", f"u{b}", style="invis")
    # The columns left to right: inputs, hidden units, outputs. Only these invisible edges
    # rank the units; the links are routed between them.
    firsts = [units[0] for units in columns.values() if units]
    for a, b in itertools.pairwise(firsts):
        graph.edge(f"u{a}", f"u{b}", style="invis", weight="10")
    for source, target, kind in network.links.tolist():
        excitatory = kind == EXCITATORY
        graph.edge(
            f"u{source}",
            f"u{target}",
            color=EXCITATORY_COLOUR if excitatory else INHIBITORY_COLOUR,
            style="solid" if excitatory else "dashed",
            arrowhead="normal" if excitatory else "tee",
            constraint="false",
        )
    return graph


def write_network_diagram(
    path: str | os.PathLike[str],
    network: Network,
    *,
    title: str = "",
    original_numbers: Mapping[int, int] | None = None,
) -> dict[str, Path]:
    """Write ``path`` (.png) and, beside it, its .svg and .dot; each file atomically."""
    path = Path(path)
    graph = network_graph(network, title=title, original_numbers=original_numbers)
    written = {"dot": write_text(path.with_suffix(".dot"), graph.source)}
    for fmt in ("svg", "png"):
        target = path.with_suffix(f".{fmt}")
        if fmt == "png":
            graph.attr(dpi=str(PNG_DPI))
        try:
            data = graph.pipe(format=fmt, engine="dot")
        except graphviz.ExecutableNotFound as error:
            raise RuntimeError(
                "network diagrams need Graphviz's dot: install Debian's graphviz "
                "(apt-get install graphviz; make setup does it when run as root)"
            ) from error
        with atomic_path(target) as tmp:
            tmp.write_bytes(data)
        written[fmt] = target
    return written
