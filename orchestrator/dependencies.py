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


def exchange_plan(system: System, descriptions: dict, outputs=None):
    """How to exchange values at an instant, and the Gauss-Seidel stepping order.

    Ports are ordered so that every input is set before the outputs that depend on it
    are read (declared dependencies; undeclared means all inputs), which works at
    port level: a loop between components through a state output is no loop. Returns
    (plan, order): plan is a list of ("set" | "get", component, [variables]), order the
    components by their first read. Raises AlgebraicLoopError naming a loop of ports.
    ``outputs`` ({component: [outputs to read]}) defaults to the connected ones. An
    input driven by an input table (``system.inputs``) is set with no read before it.
    """
    names = list(system.components)
    rank = {n: i for i, n in enumerate(names)}
    deps = {n: _output_dependencies(md) for n, md in descriptions.items()}
    if outputs is None:
        outputs = {n: [] for n in names}
        for c in system.connections:
            if c.source_variable not in outputs[c.source]:
                outputs[c.source].append(c.source_variable)
    targets = [(c.target, c.target_variable) for c in system.connections]
    targets += [(t.component, v) for t in system.inputs for v in t.variables]
    nodes = [("get", n, v) for n in names for v in outputs[n]]
    nodes += [("set", comp, var) for comp, var in targets]
    edges = {node: [] for node in nodes}
    indegree = dict.fromkeys(nodes, 0)
    for c in system.connections:
        src, dst = ("get", c.source, c.source_variable), ("set", c.target,
                                                          c.target_variable)
        edges[src].append(dst)
        indegree[dst] += 1
    for n in names:
        for out in outputs[n]:
            for comp, var in targets:
                if comp == n and var in deps[n].get(out, ()):
                    edges[("set", n, var)].append(("get", n, out))
                    indegree[("get", n, out)] += 1

    def key(node):
        kind, comp, _ = node
        return (rank[comp], kind == "get", nodes.index(node))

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
                                 + _describe_loop(system, deps))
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

