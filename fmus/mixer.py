"""Mixer: collective thrust and body torques to four rotor speed commands, as an FMI
2.0 CS FMU (astftsmc.mixer: the allocation from the rotors' geometry, inverted, and
the priority rule when rotors saturate: roll and pitch first, then yaw, then
collective thrust; docs/vehicle.md, "Mixer priority").

The vehicle's constants are those of the Multirotor plant, of the same names
(astftsmc.mixer.PARAMETERS): the String parameter ``vehicle`` loads a set of
astftsmc.vehicles.VEHICLES, and a constant the host sets overrides the set's value
(astftsmc.fmu_support.DeclaredSlave.declare_vehicle, as the Multirotor does). The
allocation is fixed when initialization ends (astftsmc.mixer.Mixer.table) and each
evaluation is one kernel call, compiled or Python (parameter ``kernel``:
step_kernels.mixer_outputs, csrc/mixer.c). Every output reacts to every input within
the instant; the FMU has no state.
"""

from operator import itemgetter

from astftsmc.fmu_support import DeclaredSlave
from astftsmc.mixer import PARAMETERS, arguments, problems
from astftsmc.mixer import Mixer as Allocation
from astftsmc.vehicles import THRUST_CURVES
from pythonfmu.default_experiment import DefaultExperiment

INPUTS = ("thrust", "u_phi", "u_theta", "u_psi")
OUTPUTS = tuple(f"rotor_speed_cmd_{i}" for i in range(1, 5)) + ("saturation",)
#: the four inputs in one call
_INPUT_VALUES = itemgetter(*INPUTS)


class Mixer(DeclaredSlave):
    author = "astftsmc-fmi"
    description = ("Mixer: collective thrust and body torques to rotor speed commands, "
                   "roll and pitch kept before yaw, attitude before thrust when rotors "
                   "saturate")
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=20.0, step_size=1e-3)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.declare_vehicle(PARAMETERS)
        self.declare_kernel()
        self.declare("thrust", "input", "collective thrust along body z", "N",
                     start=0.0, invalidates=True)
        for ax, axis in zip(("phi", "theta", "psi"), "xyz"):
            self.declare(f"u_{ax}", "input", f"torque about body {axis}", "N.m",
                         start=0.0, invalidates=True)
        for i in range(1, 5):
            self.declare(f"rotor_speed_cmd_{i}", "output", f"speed command of rotor {i}",
                         "rad/s", depends_on=INPUTS, vector_index=i - 1)
        self.declare("saturation", "output", "0: the command fits the rotor limits; "
                     "else the largest relative shortfall of roll/pitch, yaw and thrust, "
                     "in (0, 1] (astftsmc.mixer.Mixer.allocate)", "1",
                     depends_on=INPUTS, vector_index=4)
        self._table = None        # Allocation.table(), fixed when initialization ends
        self._outputs = None

    def _constants(self):
        """problems' and Allocation's arguments of the effective constants."""
        return arguments(self.vehicle_constants())

    def output_vector(self):
        """The five outputs, one kernel call (step_kernels.mixer_outputs)."""
        if self._outputs is None:
            table = self._table
            if table is None:                # initialization: the parameters as set
                constants = self._constants()
                if self.vehicle_problems() or problems(*constants):
                    return (0.0,) * 5        # refused when initialization ends
                table = Allocation(*constants).table()
            outputs = self.kernels.mixer_outputs(table, _INPUT_VALUES(self.__dict__))
            if self._table is None:
                return outputs
            self._outputs = outputs
        return self._outputs

    def inputs_changed(self):
        self._outputs = None

    def exit_initialization_mode(self):
        self.load_vehicle()
        if self.thrust_curve not in THRUST_CURVES:
            self.refuse([f"thrust_curve={self.thrust_curve!r} must be "
                         + " or ".join(map(repr, THRUST_CURVES))])
        reasons = problems(*self._constants()) + self.kernel_problems()
        if reasons:
            self.refuse(reasons)
        self._table = Allocation(*self._constants()).table()
        self._outputs = None
        self.choose_kernels()

    def do_step(self, current_time, step_size):
        return True
