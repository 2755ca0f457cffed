"""What every FMU of this project shares: declared ports with units and dependencies.

pythonfmu 0.7.0 knows neither units nor output dependencies; each slave here declares
them through :meth:`DeclaredSlave.declare`, and the build (``fmus/model_description.py``)
writes them into modelDescription.xml. This module is bundled into every FMU under a
content-hashed package name, so FMUs built from different versions of it can share one
process (pythonfmu issue #228: the first import of a module name wins).
"""

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability
from pythonfmu.enums import Fmi2Status
from pythonfmu.variables import Boolean, Integer, Real

#: Units used by the ports, as exponents of SI base units and a factor (FMI 2.0
#: BaseUnit: value in SI = factor * value + offset).
UNITS = {
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "rad/s2": {"rad": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "kg.m2": {"kg": 1, "m": 2},
    "s": {"s": 1},
    "1/s": {"s": -1},
    # for plants exported in other units (fmus/examples/)
    "deg": {"rad": 1, "factor": 0.017453292519943295},
    "deg/s": {"rad": 1, "s": -1, "factor": 0.017453292519943295},
    "mN.m": {"kg": 1, "m": 2, "s": -2, "factor": 0.001},
}


class DeclaredSlave(Fmi2Slave):
    """An Fmi2Slave whose variables carry units, descriptions and dependencies.

    ``self.declared`` maps each variable name to its unit and, for outputs, the names
    of the inputs it reacts to within the same instant (``depends_on``; an output of a
    state depends on none).
    """

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.declared = {}

    def declare(self, name, causality, description, unit=None, start=None, kind=Real,
                depends_on=(), getter=None, setter=None):
        """Register one variable; parameters are fixed, Real inputs/outputs continuous.

        Start values come from the attribute of the same name, which must exist for
        parameters and inputs.
        """
        if causality in ("parameter", "input") and start is not None:
            setattr(self, name, start)
        variability = None
        if causality == "parameter":
            variability = Fmi2Variability.fixed
        elif kind is not Real:
            variability = Fmi2Variability.discrete
        self.register_variable(kind(name, causality=getattr(Fmi2Causality, causality),
                                    description=description, variability=variability,
                                    getter=getter, setter=setter))
        self.declared[name] = dict(unit=unit, depends_on=tuple(depends_on))

    def parameter(self, name, start, description, unit=None, kind=Real):
        self.declare(name, "parameter", description, unit, start=start, kind=kind)

    def refuse(self, problems):
        """Log each reason at error level, then raise: the host sees an FMI error."""
        for problem in problems:
            self.log(f"{self.instance_name}: {problem}", Fmi2Status.error)
        raise ValueError(f"{self.instance_name}: parameters refused (reasons logged)")
