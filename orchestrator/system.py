"""The system description: what is connected to what, and how the run is set up.

A plain data model, free of any file format: the TOML scenario loader
(:mod:`orchestrator.scenario`) builds it, and so can SSP or Python code; the master
(:mod:`orchestrator.master`) takes it.
"""

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

LOOP_POLICIES = ("refuse", "solve")
ALGORITHMS = ("gauss-seidel", "jacobi")
#: component kinds: co-simulation (orchestrator.slave), model exchange
#: (orchestrator.model_exchange), and a model-exchange component's solvers and
#: settings with their defaults (None: see orchestrator.model_exchange)
KINDS = ("cs", "me")
SOLVERS = ("cvode", "euler")
SOLVER_SETTINGS = {"solver": "cvode", "rtol": 1e-5, "atol": None, "max_step": None}


@dataclass
class Component:
    """One FMU instance: its file, the values set before initialization, its rate."""
    name: str
    fmu: Path
    values: dict = field(default_factory=dict)   # parameters and start values by name
    step_multiple: int = 1                       # steps every k base steps
    #: "cs" | "me" (orchestrator.model_exchange); None: co-simulation if the FMU
    #: offers it, else model exchange
    kind: str | None = None
    #: a model-exchange component's solver settings (solver, rtol, atol, max_step)
    solver: dict = field(default_factory=dict)


def component_kind(component, md):
    """"me" or "cs": the component's ``kind``, or by default co-simulation if its FMU
    (FMPy's ModelDescription ``md``) offers it, else model exchange."""
    if component.kind is not None:
        return component.kind
    return "cs" if md.coSimulation is not None else "me"


@dataclass(frozen=True)
class Connection:
    """target = factor * source + offset, as SSP's linear transformation."""
    source: str            # component name
    source_variable: str
    target: str
    target_variable: str
    factor: float = 1.0
    offset: float = 0.0
    transform: bool = False    # a factor or offset was declared (a unit conversion)

    def __str__(self):
        text = f"{self.source}.{self.source_variable} -> {self.target}.{self.target_variable}"
        if self.transform:
            text += f" (x {self.factor:g} + {self.offset:g})"
        return text


@dataclass
class Experiment:
    start_time: float = 0.0
    stop_time: float = 1.0
    step: float = 1e-3                 # base communication step
    algorithm: str = "gauss-seidel"
    order: tuple | None = None         # Gauss-Seidel order, overriding the derived one
    # True: at each communication point an input is set before the outputs that
    # depend on it are read (direct feedthrough resolved). False: every output is
    # read, then every input set, as libcosim and FMPy's SSP runner exchange.
    feedthrough: bool = True
    # an algebraic loop: "refuse" it (naming its ports) or "solve" it at every
    # exchange (orchestrator.loops): Newton on its tear inputs until every residual
    # is within loop_tolerance (scaled by max(1, |value|)), at most loop_iterations
    algebraic_loops: str = "refuse"
    loop_tolerance: float = 1e-10
    loop_iterations: int = 50
    # error-controlled communication steps (orchestrator.algorithm.step_control):
    # a StepControl, or None for the fixed grid
    step_control: "StepControl | None" = None


@dataclass(frozen=True)
class StepControl:
    """Step doubling: a step is accepted when one step and two half steps give
    connected outputs within ``tolerance`` (scaled by max(1, |value|)); the step
    then adapts within [min_step, max_step], starting at the experiment's step."""
    tolerance: float = 1e-6
    min_step: float = 1e-9
    max_step: float = math.inf


@dataclass(frozen=True)
class InputTable:
    """Unconnected inputs of one component driven from a table in FMPy's input
    format (``fmpy simulate --input-file``): a time column first, then one column
    per input, named after it. At each of the component's communication points the
    input takes the table's value at that time (continuous Real inputs linearly
    interpolated, every other input held from the last row at or before it, the
    row after an event at its time), as FMPy applies an input table."""
    component: str
    source: Path                        # the CSV file, for messages and exports
    signals: object = field(compare=False, repr=False)   # structured array, time first

    @property
    def variables(self):
        return tuple(self.signals.dtype.names[1:])


@dataclass(frozen=True)
class Variant:
    """Another system for comparisons, in one of two forms.

    One component in its place (``component``): the controller swapped for a
    baseline, or the same FMU with some values changed. Or several components and
    their connections (``remove``, ``components``, ``connections``): the components
    named in ``remove`` leave with every connection to or from them and every input
    table driving them, ``components`` come in (new names, or removed ones in their
    place), and ``connections`` are added to the connections left; ``order``, if
    given, replaces the Gauss-Seidel order."""
    label: str
    component: str | None = None       # the one component it replaces (first form)
    fmu: Path | None = None            # None: the same FMU, values merged over its own
    values: dict = field(default_factory=dict)
    remove: tuple = ()                 # second form: components taken out
    components: dict = field(default_factory=dict)   # name -> Component coming in
    connections: tuple = ()            # Connection, added to those left
    order: tuple | None = None         # Gauss-Seidel order of the variant's components

    @property
    def replaces_several(self):
        return self.component is None


@dataclass
class System:
    name: str
    components: dict                   # name -> Component, in declaration order
    connections: list
    experiment: Experiment = field(default_factory=Experiment)
    record: tuple | None = None        # "component.variable" or fnmatch globs over
                                       # outputs; None: every output
    source: str = "<python>"           # where the description came from, for messages
    variants: dict = field(default_factory=dict)   # label -> Variant
    inputs: tuple = ()                 # InputTable: unconnected inputs from tables
    record_interval: int = 1           # a row every n-th base point (and the last)
    #: what the loader unpacked for this system (an SSP's private folder, see
    #: orchestrator.archive.PrivateFolder), shared by every copy made with replace();
    #: close() removes it. ``with ssp.load(path) as system:`` does so on every path.
    workspace: object = field(default=None, compare=False, repr=False)

    def close(self):
        """Remove what the loader unpacked (the FMUs of an SSP); safe to call twice."""
        if self.workspace is not None:
            self.workspace.cleanup()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def with_experiment(self, **changes):
        return replace(self, experiment=replace(self.experiment, **changes))

    def with_variant(self, label):
        """This system with variant ``label`` in place (KeyError naming the known)."""
        if label not in self.variants:
            raise KeyError(f"{self.source}: no variant {label!r} (variants: "
                           f"{', '.join(self.variants) or 'none'})")
        v = self.variants[label]
        if v.replaces_several:
            return replace(self._with_components_replaced(v), name=f"{self.name}-{label}")
        base = self.components[v.component]
        comp = replace(base, fmu=v.fmu or base.fmu,
                       values=dict(v.values) if v.fmu else {**base.values, **v.values})
        return replace(self, name=f"{self.name}-{label}",
                       components={**self.components, v.component: comp})

    def _with_components_replaced(self, v):
        """The second form of :class:`Variant`: a removed component's place goes to
        the incoming one of its name, the other incoming ones come last; a recorded
        name or glob whose component part names a component removed and not added
        again is dropped (one of a component put in its place applies to it); the
        Gauss-Seidel order is the variant's (None: derived)."""
        gone = set(v.remove)
        dropped = gone - set(v.components)
        components = {}
        for name, comp in self.components.items():
            if name not in gone:
                components[name] = comp
            elif name in v.components:
                components[name] = v.components[name]
        components.update(v.components)
        kept = [c for c in self.connections if c.source not in gone and c.target not in gone]
        record = self.record if self.record is None else tuple(
            item for item in self.record if item.partition(".")[0] not in dropped)
        return replace(self, components=components,
                       connections=kept + list(v.connections),
                       experiment=replace(self.experiment, order=v.order),
                       inputs=tuple(t for t in self.inputs if t.component not in gone),
                       record=record)
