"""Wind: the wind velocity (m/s, world frame, z up) as an FMI 2.0 CS FMU, a function of
time only (astftsmc.wind).

The String parameter ``kind`` chooses it: "none", "constant" (constant_x..z),
"sinusoid" (sinusoid_amplitude_*, sinusoid_frequency_* in Hz, sinusoid_phase_* in s
per axis), "ladder" (ladder_min_*, ladder_max_*, ladder_steps_*, ladder_duration_*,
ladder_sequence_* per axis) or "gust" (gust_onset_*, gust_length_*,
gust_amplitude_* per axis, ``gust_shape``). The first four are RotorPy 3.0.0's
NoWind, ConstantWind, SinusoidWind and LadderWind with the same arguments (a ladder
starts at the experiment's start time, RotorPy's first update); defaults are
RotorPy's where it has them (ConstantWind has none: 0). RotorPy has no deterministic
gust; the gust defaults (onset 1 s, length 1 s, 1 m/s on each axis, as RotorPy's
winds default to 1 m/s per axis) are ours.
"""

from astftsmc import wind
from astftsmc.fmu_support import DeclaredSlave, not_one_of
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.variables import Integer, String

#: (name, default per axis, description, unit)
_SINUSOID = (("amplitude", 1.0, "amplitude", "m/s"),
             ("frequency", 1.0, "frequency", "Hz"),
             ("phase", 0.0, "phase, in seconds added to t (RotorPy's)", "s"))
_LADDER = (("min", -1.0, "lowest level (RotorPy's min)", "m/s"),
           ("max", 1.0, "highest level (RotorPy's max)", "m/s"),
           ("duration", 1.0, "time on each level (RotorPy's duration)", "s"))
_GUST = (("onset", 1.0, "time the gust starts", "s"),
         ("length", 1.0, "length of the gust in time: rise and fall (1-cosine), "
                         "rise (MIL-F-8785C)", "s"),
         ("amplitude", 1.0, "peak wind of the gust", "m/s"))


class Wind(DeclaredSlave):
    author = "astftsmc-fmi"
    description = ("Wind velocity in the world frame: RotorPy's no, constant, sinusoid "
                   "and ladder winds, and a deterministic discrete gust")
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=20.0, step_size=1e-3)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.parameter("kind", "none", "the wind: " + ", ".join(
            f'"{k}"' for k in wind.KINDS), kind=String)
        for axis in wind.AXES:
            self.parameter(f"constant_{axis}", 0.0, f"constant wind on {axis}", "m/s")
        self._per_axis("sinusoid", _SINUSOID)
        self._per_axis("ladder", _LADDER)
        for axis in wind.AXES:
            self.parameter(f"ladder_steps_{axis}", 5, f"number of levels on {axis}, "
                           "min and max included (RotorPy's Nstep)", kind=Integer)
            self.parameter(f"ladder_sequence_{axis}", "", f"levels in turn on {axis}, "
                           '0-based indices "i j k ..." (cyclic); "" is RotorPy\'s '
                           "order 0, 1, .., steps - 1 (random_flag=False)", kind=String)
        self._per_axis("gust", _GUST)
        self.parameter("gust_shape", wind.GUST_SHAPES[0], "the gust: " + ", ".join(
            f'"{s}"' for s in wind.GUST_SHAPES), kind=String)
        for i, axis in enumerate(wind.AXES):
            self.declare(f"wind_{axis}", "output", f"wind velocity along world {axis}",
                         "m/s", vector_index=i)
        self._start = 0.0
        self._time = 0.0
        self._function = None    # fixed at the end of initialization
        self._outputs = None     # (time, output_vector() at that time)

    def _per_axis(self, prefix, fields):
        for name, value, text, unit in fields:
            for axis in wind.AXES:
                self.parameter(f"{prefix}_{name}_{axis}", value, f"{prefix} on {axis}: "
                               f"{text}", unit)

    def _axes(self, prefix, *names):
        return tuple(tuple(getattr(self, f"{prefix}_{n}_{axis}") for n in names)
                     for axis in wind.AXES)

    def _build(self):
        """(the wind function, or None, and why not)."""
        bad = not_one_of("kind", self.kind, wind.KINDS)
        if bad:
            return None, bad
        bad = self.non_finite_parameters()
        if bad:
            return None, bad
        if self.kind == "none":
            return wind.no_wind(), []
        if self.kind == "constant":
            return wind.constant(tuple(getattr(self, f"constant_{a}")
                                       for a in wind.AXES)), []
        if self.kind == "sinusoid":
            a, f, p = zip(*self._axes("sinusoid", "amplitude", "frequency", "phase"))
            return wind.sinusoid(a, f, p), []
        if self.kind == "ladder":
            return self._ladder()
        return self._gust()

    def _ladder(self):
        problems, axes = [], []
        for axis, (low, high, steps, duration, text) in zip(wind.AXES, self._axes(
                "ladder", "min", "max", "steps", "duration", "sequence")):
            reasons = wind.ladder_problems(axis, low, high, steps, duration)
            if reasons:         # a sequence is checked against a valid step count
                problems += reasons
                continue
            try:
                sequence = wind.parse_sequence(text, f"ladder_sequence_{axis}", steps)
            except ValueError as e:
                problems.append(str(e))
                continue
            axes.append((low, high, steps, duration, sequence))
        if problems:
            return None, problems
        return wind.ladder(axes, self._start), []

    def _gust(self):
        problems = not_one_of("gust_shape", self.gust_shape, wind.GUST_SHAPES)
        axes = self._axes("gust", "onset", "length", "amplitude")
        for axis, (_, length, _) in zip(wind.AXES, axes):
            problems += wind.gust_problems(axis, length)
        if problems:
            return None, problems
        return wind.gust(axes, self.gust_shape), []

    def output_vector(self):
        """wind_x, wind_y, wind_z at the current time."""
        if self._function is None:      # initialization: the parameters as set
            function = self._build()[0]
            return function(self._time) if function else (0.0, 0.0, 0.0)
        if self._outputs is None or self._outputs[0] != self._time:
            self._outputs = (self._time, self._function(self._time))
        return self._outputs[1]

    def setup_experiment(self, start_time, stop_time, tolerance):
        self._start = self._time = start_time

    def exit_initialization_mode(self):
        function, reasons = self._build()
        if reasons:
            self.refuse(reasons)
        self._function = function
        self._outputs = None

    def do_step(self, current_time, step_size):
        self._time = current_time + step_size
        return True
