"""The port graph of a system at one instant: which inputs must be set before which
outputs are read.

Ports are ordered so that an input is set before any output that depends on it
within the instant is read (declared ModelStructure/Outputs dependencies; none
declared means all inputs), so direct feedthrough is consistent at that point. A
cycle of such dependencies through the connections is a real algebraic loop
(:class:`AlgebraicLoopError`, naming its ports); a loop through a state output is
none. The algorithms (:mod:`orchestrator.algorithm`) walk the plan this module
derives.
"""

import heapq
from dataclasses import dataclass

from .system import System


class AlgebraicLoopError(ValueError):
    """Outputs that depend on themselves within one instant through the connections."""


def _output_dependencies(md):
    """{output: set of inputs it depends on within the instant}."""
    inputs = {v.name for v in md.modelVariables if v.causality == "input"}
    deps = {}
    for unknown in md.outputs:
        if unknown.dependencies is None:        # FMI: not declared = all inputs
            deps[unknown.variable.name] = set(inputs)
        else:
            deps[unknown.variable.name] = {d.name for d in unknown.dependencies
                                           if d.name in inputs}
    for v in md.modelVariables:
        if v.causality == "output" and v.name not in deps:
            deps[v.name] = set(inputs)
    return deps


def _port_graph(system, deps, outputs, torn=frozenset()):
    """(nodes, edges) of the ports at an instant: ("get", component, output) and
    ("set", component, input) nodes, an edge from a connection's source to its
    target and from an input to each output that depends on it. A connection into a
    ``torn`` input ((component, input)) has no edge: a loop solver sets that input."""
    names = list(system.components)
    targets = [(c.target, c.target_variable) for c in system.connections]
    targets += [(t.component, v) for t in system.inputs for v in t.variables]
    nodes = [("get", n, v) for n in names for v in outputs[n]]
    nodes += [("set", comp, var) for comp, var in targets]
    edges = {node: [] for node in nodes}
    for c in system.connections:
        if (c.target, c.target_variable) not in torn:
            edges[("get", c.source, c.source_variable)].append(
                ("set", c.target, c.target_variable))
    for n in names:
        for out in outputs[n]:
            for comp, var in targets:
                if comp == n and var in deps[n].get(out, ()):
                    edges[("set", n, var)].append(("get", n, out))
    return nodes, edges


def _connected_outputs(system):
    outputs = {n: [] for n in system.components}
    for c in system.connections:
        if c.source_variable not in outputs[c.source]:
            outputs[c.source].append(c.source_variable)
    return outputs


def exchange_plan(system: System, descriptions: dict, outputs=None, torn=frozenset()):
    """How to exchange values at an instant, and the Gauss-Seidel stepping order.

    Ports are ordered so that every input is set before the outputs that depend on it
    are read (declared dependencies; undeclared means all inputs), which works at
    port level: a loop between components through a state output is no loop. Returns
    (plan, order): plan is a list of ("set" | "get", component, [variables]), order the
    components by their first read. Raises AlgebraicLoopError naming a loop of ports.
    ``outputs`` ({component: [outputs to read]}) defaults to the connected ones. An
    input driven by an input table (``system.inputs``) is set with no read before it;
    so is a ``torn`` input (:func:`algebraic_loops`).
    """
    names = list(system.components)
    rank = {n: i for i, n in enumerate(names)}
    deps = {n: _output_dependencies(md) for n, md in descriptions.items()}
    if outputs is None:
        outputs = _connected_outputs(system)
    nodes, edges = _port_graph(system, deps, outputs, torn)
    indegree = dict.fromkeys(nodes, 0)
    for node in nodes:
        for nxt in edges[node]:
            indegree[nxt] += 1
    position = {node: i for i, node in enumerate(nodes)}

    def key(node):
        kind, comp, _ = node
        return (rank[comp], kind == "get", position[node])

    ready = [key(n) + (n,) for n in nodes if indegree[n] == 0]
    heapq.heapify(ready)
    sequence = []
    while ready:
        node = heapq.heappop(ready)[-1]
        sequence.append(node)
        for nxt in edges[node]:
            indegree[nxt] -= 1
            if indegree[nxt] == 0:
                heapq.heappush(ready, key(nxt) + (nxt,))
    if len(sequence) < len(nodes):
        raise AlgebraicLoopError(f"{system.source}: algebraic loop: "
                                 + _describe_loop(system, deps)
                                 + ' ([experiment] algebraic_loops = "solve" solves it)')
    plan = []
    for kind, comp, var in sequence:
        if plan and plan[-1][0] == kind and plan[-1][1] == comp:
            plan[-1][2].append(var)
        else:
            plan.append((kind, comp, [var]))
    order = []
    for kind, comp, _ in plan:
        if kind == "get" and comp not in order:
            order.append(comp)
    order += [n for n in names if n not in order]      # components nobody reads
    return plan, tuple(order)


def exchange_order(system: System, descriptions: dict):
    """The Gauss-Seidel stepping order derived from dependencies and connections."""
    return exchange_plan(system, descriptions)[1]


def _describe_loop(system, deps):
    """One cycle of the port graph (output -> input by connection, input -> output by
    dependency), as text."""
    edges = {}
    for c in system.connections:
        edges.setdefault((c.source, c.source_variable), []).append(
            (c.target, c.target_variable))
    for comp, d in deps.items():
        for out, ins in d.items():
            for i in ins:
                edges.setdefault((comp, i), []).append((comp, out))
    return _cycle(edges)


def _cycle(edges):
    """One cycle of ``edges`` ({(component, variable): [the ports it leads to]}), as
    "a.y -> b.u -> b.y -> a.u -> a.y"."""
    state, stack = {}, []

    def visit(node):
        state[node] = 1
        stack.append(node)
        for nxt in edges.get(node, ()):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state:
                found = visit(nxt)
                if found:
                    return found
        state[node] = 2
        stack.pop()
        return None

    for node in list(edges):
        if node not in state:
            loop = visit(node)
            if loop:
                return " -> ".join(f"{c}.{v}" for c, v in loop)
    return "no cycle of ports found"



@dataclass(frozen=True)
class Loop:
    """One algebraic loop: a strongly connected set of ports at an instant."""
    text: str               # one cycle of it, "a.y -> b.u -> b.y -> a.u -> a.y"
    ports: frozenset        # every (component, variable) in it
    tears: tuple            # the (component, input)s a solver sets: cut there, no cycle


def _strongly_connected(nodes, edges):
    """Tarjan's strongly connected components of more than one node, in the order
    their first node appears in ``nodes``."""
    index, low, on_stack, stack, found = {}, {}, set(), [], []

    def visit(node):
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for nxt in edges.get(node, ()):
            if nxt not in index:
                visit(nxt)
                low[node] = min(low[node], low[nxt])
            elif nxt in on_stack:
                low[node] = min(low[node], index[nxt])
        if low[node] == index[node]:
            component = []
            while True:
                top = stack.pop()
                on_stack.discard(top)
                component.append(top)
                if top == node:
                    break
            if len(component) > 1:
                found.append(set(component))

    for node in nodes:
        if node not in index:
            visit(node)
    position = {node: i for i, node in enumerate(nodes)}
    return sorted(found, key=lambda c: min(position[n] for n in c))


def _tears(nodes, edges, component):
    """Inputs of ``component`` (a strongly connected set of nodes) whose incoming
    connection, cut, leaves no cycle: taken greedily in node order (a minimal tear
    set is NP-hard; the loops of a co-simulation are small)."""
    tears = []
    for node in (n for n in nodes if n in component and n[0] == "set"):
        tears.append(node)
        cut = {n: [m for m in edges[n] if m in component and m not in tears]
               for n in component}
        if not _strongly_connected([n for n in nodes if n in component], cut):
            return tuple((comp, var) for _, comp, var in tears)
    raise AssertionError("a cycle with no input")        # every cycle has a set node


def algebraic_loops(system: System, descriptions: dict):
    """The algebraic loops of ``system`` (:class:`Loop`), in plan order; [] if none."""
    deps = {n: _output_dependencies(md) for n, md in descriptions.items()}
    nodes, edges = _port_graph(system, deps, _connected_outputs(system))
    loops = []
    for component in _strongly_connected(nodes, edges):
        ports = {(comp, var) for _, comp, var in component}
        inner = {node[1:]: [nxt[1:] for nxt in edges[node] if nxt in component]
                 for node in nodes if node in component}     # from its first output
        text = _cycle(inner)
        loops.append(Loop(text, frozenset(ports), _tears(nodes, edges, component)))
    return loops
