"""Disturbance: the matched and mismatched disturbance signals as an FMI 2.0 CS FMU.

Each of the six outputs has its own profile (``astftsmc.signals.disturbance``):

    d(t) = offset + step_height [t >= step_time]
           + A(t) sin(omega t + phase) + noise_std n(t)

A(t) is ``amplitude`` until the first of ``schedule_n`` breakpoints, then
``schedule_A<k>`` from ``schedule_t<k>`` on (the paper's robustness test). n(t) is
band-limited noise, reproducible from ``noise_seed`` at any host step. The outputs are
functions of time only (astftsmc.step_kernels.disturbance_outputs, compiled or Python:
parameter ``kernel``). Defaults are the paper's Case 2.
"""

from astftsmc.fmu_support import DeclaredSlave
from astftsmc.paper import CASE2
from astftsmc.signals import SCHEDULE_POINTS, DisturbanceProfile
from astftsmc.step_kernels import PYTHON
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.variables import Integer

AXES = ("phi", "theta", "psi")
OUTPUTS = tuple(f"d1_{ax}" for ax in AXES) + tuple(f"d2_{ax}" for ax in AXES)
_DOCS = {
    "offset": "constant offset",
    "amplitude": "sine amplitude A before the first schedule breakpoint",
    "omega": "angular frequency of the sine",
    "phase": "phase of the sine (pi/2 gives a cosine)",
    "step_time": "time of the step",
    "step_height": "height of the step",
    "noise_std": "standard deviation of the noise samples (between them the linear "
                 "interpolation lowers it, to sqrt(2/3) of this on average)",
    "noise_sample_time": "interval between independent noise samples (linearly "
                         "interpolated)",
}


class Disturbance(DeclaredSlave):
    author = "astftsmc-fmi"
    description = ("Matched (d2) and mismatched (d1) disturbance signals: constant, "
                   "sine, amplitude schedule, step and seeded band-limited noise")
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=20.0, step_size=1e-3)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        defaults = dict(zip(OUTPUTS, tuple(CASE2.d1) + tuple(CASE2.d2)))
        for i, out in enumerate(OUTPUTS):
            unit = "rad/s" if out.startswith("d1") else "rad/s2"
            units = dict(offset=unit, amplitude=unit, omega="rad/s", phase="rad",
                         step_time="s", step_height=unit, noise_std=unit,
                         noise_sample_time="s")
            p = defaults[out]
            for field, doc in _DOCS.items():
                self.parameter(f"{out}_{field}", getattr(p, field), f"{out}: {doc}",
                               units[field])
            self.parameter(f"{out}_noise_seed", i + 1, f"{out}: seed of the noise",
                           kind=Integer)
            self.parameter(f"{out}_schedule_n", len(p.schedule), f"{out}: number of "
                           f"amplitude breakpoints in use (0 to {SCHEDULE_POINTS})",
                           kind=Integer)
            for k in range(1, SCHEDULE_POINTS + 1):
                t_k, a_k = p.schedule[k - 1] if k <= len(p.schedule) else (0.0, 0.0)
                self.parameter(f"{out}_schedule_t{k}", t_k, f"{out}: time of amplitude "
                               f"breakpoint {k}", "s")
                self.parameter(f"{out}_schedule_A{k}", a_k, f"{out}: sine amplitude "
                               f"from breakpoint {k} on", unit)
        self.declare_kernel()
        for i, out in enumerate(OUTPUTS):
            self.declare(out, "output",
                         ("mismatched disturbance " if out.startswith("d1") else
                          "matched disturbance ") + out,
                         "rad/s" if out.startswith("d1") else "rad/s2", vector_index=i)
        self._time = 0.0
        self._profiles = None   # fixed at the end of initialization, in OUTPUTS order
        self._outputs = None    # (time, output_vector() at that time)

    def _read_profile(self, out):
        get = lambda field: getattr(self, f"{out}_{field}")  # noqa: E731
        n = get("schedule_n")
        schedule = tuple((get(f"schedule_t{k}"), get(f"schedule_A{k}"))
                         for k in range(1, min(max(n, 0), SCHEDULE_POINTS) + 1))
        return DisturbanceProfile(**{f: get(f) for f in _DOCS}, schedule=schedule,
                                  noise_seed=get("noise_seed"))

    def output_vector(self):
        """The six outputs at the current time, one kernel call per time."""
        if self._profiles is None:
            profiles = tuple(self._read_profile(out) for out in OUTPUTS)
            return PYTHON.disturbance_outputs(self._time, profiles)
        if self._outputs is None or self._outputs[0] != self._time:
            self._outputs = (self._time,
                             self.kernels.disturbance_outputs(self._time, self._profiles))
        return self._outputs[1]

    def setup_experiment(self, start_time, stop_time, tolerance):
        self._time = start_time

    def exit_initialization_mode(self):
        problems = []
        for out in OUTPUTS:
            n = getattr(self, f"{out}_schedule_n")
            if not 0 <= n <= SCHEDULE_POINTS:
                problems.append(f"{out}_schedule_n={n} must be in 0..{SCHEDULE_POINTS}")
                continue
            times = [getattr(self, f"{out}_schedule_t{k}") for k in range(1, n + 1)]
            if any(b <= a for a, b in zip(times, times[1:])):
                problems.append(f"{out}_schedule_t1..t{n}={times} must increase")
            if getattr(self, f"{out}_noise_std") != 0.0 and \
                    not getattr(self, f"{out}_noise_sample_time") > 0.0:
                problems.append(f"{out}_noise_sample_time must be positive when "
                                f"{out}_noise_std is not 0")
        problems += self.kernel_problems()
        if problems:
            self.refuse(problems)
        self._profiles = tuple(self._read_profile(out) for out in OUTPUTS)
        self._outputs = None
        self.choose_kernels()

    def do_step(self, current_time, step_size):
        self._time = current_time + step_size
        return True
