"""AttitudeReference: the attitude reference and its derivatives as an FMI 2.0 CS FMU.

Per axis x_ref(t) = offset + amplitude sin(omega t + phase), with the first and second
derivatives computed analytically (``astftsmc.signals.harmonic``), not by differencing;
all nine outputs in one call of astftsmc.step_kernels.reference_outputs, compiled or
Python (parameter ``kernel``). Defaults are the paper's Cases 1 and 2 (0.1 cos t,
0.1 sin t, 0.1 sin t).
"""

from astftsmc.fmu_support import DeclaredSlave
from astftsmc.paper import CASE2
from astftsmc.signals import Harmonic
from astftsmc.step_kernels import PYTHON
from pythonfmu.default_experiment import DefaultExperiment

AXES = ("phi", "theta", "psi")


class AttitudeReference(DeclaredSlave):
    author = "astftsmc-fmi"
    description = "Harmonic attitude reference with analytic first and second derivatives"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=20.0, step_size=1e-3)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for ax, h in zip(AXES, CASE2.references):
            self.parameter(f"{ax}_offset", h.offset, f"constant part of {ax}_ref", "rad")
            self.parameter(f"{ax}_amplitude", h.amplitude, f"amplitude of {ax}_ref", "rad")
            self.parameter(f"{ax}_omega", h.omega, f"angular frequency of {ax}_ref",
                           "rad/s")
            self.parameter(f"{ax}_phase", h.phase, f"phase of {ax}_ref (pi/2: cosine)",
                           "rad")
        self.declare_kernel()
        for order, (prefix, unit) in enumerate((("", "rad"), ("d", "rad/s"),
                                                ("dd", "rad/s2"))):
            for i, ax in enumerate(AXES):
                self.declare(f"{prefix}{ax}_ref", "output",
                             ("reference ", "first derivative of reference ",
                              "second derivative of reference ")[order] + ax, unit,
                             vector_index=3 * order + i)
        self._time = 0.0
        self._harmonics = None  # fixed at the end of initialization
        self._outputs = None    # (time, output_vector() at that time)

    def _harmonic(self, i):
        ax = AXES[i]
        return Harmonic(*(getattr(self, f"{ax}_{f}") for f in Harmonic._fields))

    def output_vector(self):
        """x_ref, then x_ref', then x_ref'' per axis at the current time."""
        if self._harmonics is None:
            harmonics = tuple(self._harmonic(i) for i in range(3))
            return PYTHON.reference_outputs(self._time, harmonics)
        if self._outputs is None or self._outputs[0] != self._time:
            self._outputs = (self._time,
                             self.kernels.reference_outputs(self._time, self._harmonics))
        return self._outputs[1]

    def setup_experiment(self, start_time, stop_time, tolerance):
        self._time = start_time

    def exit_initialization_mode(self):
        problems = self.kernel_problems()
        if problems:
            self.refuse(problems)
        self._harmonics = tuple(self._harmonic(i) for i in range(3))
        self._outputs = None
        self.choose_kernels()

    def do_step(self, current_time, step_size):
        self._time = current_time + step_size
        return True
