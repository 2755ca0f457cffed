"""What every FMU of this project shares: declared ports with units and dependencies.

pythonfmu 0.7.0 knows neither units nor output dependencies; each slave here declares
them through :meth:`DeclaredSlave.declare`, and the build (``fmus/model_description.py``)
writes them into modelDescription.xml. This module is bundled into every FMU under a
content-hashed package name, so FMUs built from different versions of it can share one
process (pythonfmu issue #228: the first import of a module name wins).
"""

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability
from pythonfmu.enums import Fmi2Status
from pythonfmu.variables import Real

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


PLANT_AXES = ("phi", "theta", "psi")
PLANT_STATES = ("phi", "theta", "psi", "dphi", "dtheta", "dpsi")


def declare_plant_contract(slave, J, x0, euler_state, body_rates):
    """The plant port contract on ``slave``: parameters Jxx, Jyy, Jzz, phi0 .. dpsi0,
    internal_step; inputs u_*, d1_*, d2_*; outputs phi .. dpsi from
    ``euler_state()`` (6 values) and p, q, r from ``body_rates()``. Outputs are states:
    no same-instant dependencies."""
    for name, value in zip(("Jxx", "Jyy", "Jzz"), J):
        slave.parameter(name, value, f"principal moment of inertia {name}", "kg.m2")
    for name, value in zip(PLANT_STATES, x0):
        slave.parameter(f"{name}0", value, f"start value of {name}",
                        "rad" if name in PLANT_AXES else "rad/s")
    slave.parameter("internal_step", 1e-4, "longest RK4 step inside a communication "
                    "step", "s")
    for ax in PLANT_AXES:
        slave.declare(f"u_{ax}", "input", f"control torque about the {ax} body axis",
                      "N.m", start=0.0)
    for ax in PLANT_AXES:
        slave.declare(f"d1_{ax}", "input", f"mismatched disturbance on {ax}' (x1' = "
                      "x2 + d1)", "rad/s", start=0.0)
    for ax in PLANT_AXES:
        slave.declare(f"d2_{ax}", "input", f"matched disturbance on d{ax}' (x2' = f + "
                      "g U + d2)", "rad/s2", start=0.0)
    for i, name in enumerate(PLANT_STATES):
        slave.declare(name, "output",
                      f"Euler angle {name}" if i < 3 else f"Euler angle rate {name}",
                      "rad" if i < 3 else "rad/s", getter=lambda i=i: euler_state()[i])
    for i, name in enumerate(("p", "q", "r")):
        slave.declare(name, "output", f"body rate {name} = (Psi x2)[{i}]", "rad/s",
                      getter=lambda i=i: body_rates()[i])


def plant_inputs(slave):
    """(u, d1, d2) as three tuples, read once per step."""
    return tuple(tuple(getattr(slave, f"{k}_{ax}") for ax in PLANT_AXES)
                 for k in ("u", "d1", "d2"))
