"""Mixer: collective thrust and body torques to four rotor speed commands, as an FMI
2.0 CS FMU (astftsmc.mixer: the allocation from the rotors' geometry, inverted, and
the priority rule when rotors saturate: roll and pitch first, then yaw, then
collective thrust; docs/vehicle_gnc.md, "Mixer priority").

The vehicle's constants are parameters, with the AscTec Hummingbird's values as
defaults, copied from RotorPy 3.0.0's rotorpy/vehicles/hummingbird_params.py (arm
d = 0.17 m, rotors at d (+-0.70710678118, +-0.70710678118), directions 1, -1, 1, -1,
k_eta = 5.57e-6, k_m = 1.36e-7, speeds 0 to 1500 rad/s). Every output reacts to
every input within the instant; the FMU has no state.
"""

from astftsmc.fmu_support import DeclaredSlave
from astftsmc.mixer import Mixer as Allocation
from astftsmc.mixer import problems
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.variables import Integer

#: rotorpy/vehicles/hummingbird_params.py: d = 0.17 and rotor_pos r1..r4
_D = 0.17
HUMMINGBIRD_ROTORS = ((_D * 0.70710678118, _D * 0.70710678118),
                      (_D * 0.70710678118, _D * -0.70710678118),
                      (_D * -0.70710678118, _D * -0.70710678118),
                      (_D * -0.70710678118, _D * 0.70710678118))
HUMMINGBIRD_DIRECTIONS = (1, -1, 1, -1)
INPUTS = ("thrust", "u_phi", "u_theta", "u_psi")
OUTPUTS = tuple(f"rotor_speed_cmd_{i}" for i in range(1, 5)) + ("saturation",)


class Mixer(DeclaredSlave):
    author = "astftsmc-fmi"
    description = ("Mixer: collective thrust and body torques to rotor speed commands, "
                   "roll and pitch kept before yaw, attitude before thrust when rotors "
                   "saturate")
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=20.0, step_size=1e-3)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for i, ((x, y), d) in enumerate(zip(HUMMINGBIRD_ROTORS, HUMMINGBIRD_DIRECTIONS),
                                        1):
            self.parameter(f"rotor_x_{i}", x, f"body x of rotor {i} (forward)", "m")
            self.parameter(f"rotor_y_{i}", y, f"body y of rotor {i} (left)", "m")
            self.parameter(f"rotor_direction_{i}", d, f"rotor {i}'s yaw moment is "
                           f"rotor_direction_{i} k_m w^2 about body z (1 or -1)",
                           kind=Integer)
        self.parameter("k_eta", 5.57e-6, "thrust coefficient: thrust k_eta w^2",
                       "N.s2/rad2")
        self.parameter("k_m", 1.36e-7, "yaw moment coefficient: k_m w^2", "N.m.s2/rad2")
        self.parameter("rotor_speed_min", 0.0, "lowest rotor speed", "rad/s")
        self.parameter("rotor_speed_max", 1500.0, "highest rotor speed", "rad/s")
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
        self._allocation = None   # fixed at the end of initialization
        self._outputs = None

    def _constants(self):
        return ([getattr(self, f"rotor_x_{i}") for i in range(1, 5)],
                [getattr(self, f"rotor_y_{i}") for i in range(1, 5)],
                [getattr(self, f"rotor_direction_{i}") for i in range(1, 5)],
                self.k_eta, self.k_m, self.rotor_speed_min, self.rotor_speed_max)

    def output_vector(self):
        if self._outputs is None:
            allocation = self._allocation
            if allocation is None:           # initialization: the parameters as set
                constants = self._constants()
                if problems(*constants):
                    return (0.0,) * 5        # refused when initialization ends
                allocation = Allocation(*constants)
            speeds, saturation, _ = allocation.allocate(
                *(getattr(self, name) for name in INPUTS))
            outputs = (*speeds, saturation)
            if self._allocation is None:
                return outputs
            self._outputs = outputs
        return self._outputs

    def inputs_changed(self):
        self._outputs = None

    def exit_initialization_mode(self):
        reasons = problems(*self._constants())
        if reasons:
            self.refuse(reasons)
        self._allocation = Allocation(*self._constants())
        self._outputs = None

    def do_step(self, current_time, step_size):
        return True
