"""What every FMU of this project shares: declared ports with units and dependencies.

pythonfmu 0.7.0 knows neither units nor output dependencies; each slave here declares
them through :meth:`DeclaredSlave.declare`, and the build (``fmus/model_description.py``)
writes them into modelDescription.xml. This module is bundled into every FMU under a
content-hashed package name, so FMUs built from different versions of it can share one
process (pythonfmu issue #228: the first import of a module name wins).

Every FMU steps with one of two interchangeable kernel sets
(:mod:`astftsmc.step_kernels`): the compiled C kernels bundled in the FMU's
``binaries/<platform>/`` (default) or the Python reference, chosen by the String
parameter ``kernel`` when initialization ends. An FMU computes all its outputs in one
kernel call (:meth:`DeclaredSlave.output_vector`, cached until an input or the state
changes), and its fmi2GetReal/fmi2SetReal take a precomputed path per list of
value references, since pythonfmu would otherwise call one Python getter per variable.
"""

from math import isfinite
from operator import itemgetter

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability
from pythonfmu.enums import Fmi2Status
from pythonfmu.variables import Real, String

from . import compiled, pythonfmu_exit
from .step_kernels import KERNELS, PYTHON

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
    # the vehicle: Multirotor (fmus/multirotor.py; rpm = 2 pi / 60 rad/s), Trajectory,
    # PositionLoop, Mixer
    "1": {},                # dimensionless (the quaternion's components)
    "m": {"m": 1},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "kg": {"kg": 1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "kg/m": {"kg": 1, "m": -1},
    "kg/rad": {"kg": 1, "rad": -1},
    "kg.m/rad": {"kg": 1, "m": 1, "rad": -1},
    "N.s2/rad2": {"kg": 1, "m": 1, "rad": -2},
    "N.m.s2/rad2": {"kg": 1, "m": 2, "rad": -2},
    "N/rpm": {"kg": 1, "m": 1, "s": -1, "rad": -1, "factor": 9.549296585513721},
    "N/rpm2": {"kg": 1, "m": 1, "rad": -2, "factor": 91.18906527810401},
    "N.m/rpm": {"kg": 1, "m": 2, "s": -1, "rad": -1, "factor": 9.549296585513721},
    "N.m/rpm2": {"kg": 1, "m": 2, "rad": -2, "factor": 91.18906527810401},
    "m/s3": {"m": 1, "s": -3},
    "m/s4": {"m": 1, "s": -4},
    "Hz": {"s": -1},
    "1/s2": {"s": -2},
}


class DeclaredSlave(Fmi2Slave):
    """An Fmi2Slave whose variables carry units, descriptions and dependencies.

    ``self.declared`` maps each variable name to its unit and, for outputs, the names
    of the inputs it reacts to within the same instant (``depends_on``; an output of a
    state depends on none).
    """

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        pythonfmu_exit.guard(self.resources, self.modelName)
        self.declared = {}
        self.kernels = PYTHON     # until exit_initialization_mode chooses
        self._vector_index = {}   # value reference -> index into output_vector()
        self._plain_reals = {}    # value reference -> (attribute, invalidates)
        self._get_plans = {}      # tuple of value references -> getter of all
        self._set_plans = {}

    def declare(self, name, causality, description, unit=None, start=None, kind=Real,
                depends_on=(), getter=None, setter=None, vector_index=None,
                invalidates=False):
        """Register one variable; parameters are fixed, Real inputs/outputs continuous.

        Start values come from the attribute of the same name, which must exist for
        parameters and inputs. An output with ``vector_index`` i is
        ``output_vector()[i]``; setting an input declared with ``invalidates`` calls
        :meth:`inputs_changed`.
        """
        if causality in ("parameter", "input") and start is not None:
            setattr(self, name, start)
        variability = None
        if causality == "parameter":
            variability = Fmi2Variability.fixed
        elif kind is not Real:
            variability = Fmi2Variability.discrete
        if vector_index is not None:
            getter = lambda: self.output_vector()[vector_index]  # noqa: E731
        if invalidates and setter is None:
            def setter(value, name=name):
                setattr(self, name, value)
                self.inputs_changed()
        own_setter = setter is not None
        var = kind(name, causality=getattr(Fmi2Causality, causality),
                   description=description, variability=variability,
                   getter=getter, setter=setter)
        self.register_variable(var)
        self.declared[name] = dict(unit=unit, depends_on=tuple(depends_on))
        if vector_index is not None:
            self._vector_index[var.value_reference] = vector_index
        if kind is Real and causality in ("parameter", "input") and \
                (invalidates or not own_setter):
            self._plain_reals[var.value_reference] = (name, invalidates)

    def parameter(self, name, start, description, unit=None, kind=Real):
        self.declare(name, "parameter", description, unit, start=start, kind=kind)

    # -- outputs in one kernel call, and a fast fmi2GetReal / fmi2SetReal --------------

    def output_vector(self):
        """Every output declared with a ``vector_index``, from one kernel call."""
        raise NotImplementedError

    def inputs_changed(self):
        """Called after an input declared with ``invalidates`` was set."""

    def get_real(self, vrs):
        plan = self._get_plans.get(tuple(vrs))
        if plan is None:
            plan = self._get_plan(tuple(vrs))
        return plan()

    def _get_plan(self, vrs):
        index = self._vector_index
        if vrs and all(vr in index for vr in vrs):
            vector = self.output_vector
            if len(vrs) == 1:
                i = index[vrs[0]]
                plan = lambda: [vector()[i]]  # noqa: E731
            else:
                pick = itemgetter(*(index[vr] for vr in vrs))
                plan = lambda: list(pick(vector()))  # noqa: E731
        else:
            # pythonfmu's own loop: same types, and the same TypeError or KeyError
            plan = lambda: Fmi2Slave.get_real(self, list(vrs))  # noqa: E731
        return self._remember(self._get_plans, vrs, plan)

    def set_real(self, vrs, values):
        plan = self._set_plans.get(tuple(vrs))
        if plan is None:
            plan = self._set_plan(tuple(vrs))
        plan(values)

    def _set_plan(self, vrs):
        plain = self._plain_reals
        if not all(vr in plain for vr in vrs):
            plan = lambda values: Fmi2Slave.set_real(self, list(vrs), values)  # noqa
            return self._remember(self._set_plans, vrs, plan)
        names = tuple(plain[vr][0] for vr in vrs)
        invalidates = any(plain[vr][1] for vr in vrs)
        attributes = self.__dict__

        def plan(values):
            attributes.update(zip(names, values))
            if invalidates:
                self.inputs_changed()
        return self._remember(self._set_plans, vrs, plan)

    @staticmethod
    def _remember(plans, vrs, plan):
        if len(plans) > 256:      # a host with ever new lists: keep memory bounded
            plans.clear()
        plans[vrs] = plan
        return plan

    # -- the kernel parameter -----------------------------------------------------------

    def declare_kernel(self):
        self.declare("kernel", "parameter", 'step kernel: "compiled" (C99, bundled '
                     'in binaries/<platform>/; if it is missing or cannot load here the '
                     'FMU logs a warning once and runs "python") or "python" (the '
                     'readable reference in astftsmc.step_kernels; same results)',
                     start="compiled", kind=String)

    def kernel_problems(self):
        if self.kernel in KERNELS:
            return []
        return [f"kernel={self.kernel!r} must be " + " or ".join(map(repr, KERNELS))]

    def choose_kernels(self):
        """self.kernels by the ``kernel`` parameter: the compiled kernels bundled with
        this FMU, or with one warning naming the reason, the Python ones."""
        self.kernels = PYTHON
        if self.kernel == "python":
            return
        try:
            if not self.resources:
                raise compiled.KernelUnavailable("the host gave no resources folder")
            self.kernels = compiled.load(compiled.bundled_library(self.resources))
        except compiled.KernelUnavailable as e:
            self.log(f"{self.instance_name}: compiled kernel not used, running the "
                     f"Python kernel: {e}", Fmi2Status.warning)

    def non_finite_parameters(self):
        """'name=value must be finite' for each Real parameter that is not."""
        return [f"{v.name}={v.getter()!r} must be finite" for v in self.vars.values()
                if v.causality.name == "parameter" and isinstance(v.getter(), float)
                and not isfinite(v.getter())]

    def refuse(self, problems):
        """Log each reason at error level, then raise: the host sees an FMI error."""
        for problem in problems:
            self.log(f"{self.instance_name}: {problem}", Fmi2Status.error)
        raise ValueError(f"{self.instance_name}: parameters refused (reasons logged)")


def not_one_of(name, value, choices):
    """["name='value' must be one of 'a', 'b', ..."] if value is none of ``choices``,
    else []: a String parameter's refusal."""
    if value in choices:
        return []
    return [f"{name}={value!r} must be one of " + ", ".join(map(repr, choices))]


PLANT_AXES = ("phi", "theta", "psi")
PLANT_STATES = ("phi", "theta", "psi", "dphi", "dtheta", "dpsi")


def declare_plant_contract(slave, J, x0):
    """The plant port contract on ``slave``: parameters Jxx, Jyy, Jzz, phi0 .. dpsi0,
    internal_step, kernel; inputs u_*, d1_*, d2_*; outputs phi .. dpsi, p, q, r, the
    nine values of ``slave.output_vector()``. Outputs are states: no same-instant
    dependencies."""
    for name, value in zip(("Jxx", "Jyy", "Jzz"), J):
        slave.parameter(name, value, f"principal moment of inertia {name}", "kg.m2")
    for name, value in zip(PLANT_STATES, x0):
        slave.parameter(f"{name}0", value, f"start value of {name}",
                        "rad" if name in PLANT_AXES else "rad/s")
    slave.parameter("internal_step", 1e-4, "longest RK4 step inside a communication "
                    "step", "s")
    slave.declare_kernel()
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
                      "rad" if i < 3 else "rad/s", vector_index=i)
    for i, name in enumerate(("p", "q", "r")):
        slave.declare(name, "output", f"body rate {name} = (Psi x2)[{i}]", "rad/s",
                      vector_index=6 + i)


_PLANT_INPUTS = tuple(itemgetter(*(f"{k}_{ax}" for ax in PLANT_AXES))
                      for k in ("u", "d1", "d2"))


def plant_inputs(slave):
    """(u, d1, d2) as three tuples, read once per step."""
    attributes = slave.__dict__
    return tuple(get(attributes) for get in _PLANT_INPUTS)
