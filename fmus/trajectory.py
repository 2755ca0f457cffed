"""Trajectory: flat outputs (position with its derivatives up to snap, yaw with two)
as an FMI 2.0 CS FMU, functions of time only (astftsmc.trajectories, RotorPy's
trajectories on ``math``).

The String parameter ``kind`` chooses the trajectory: "hover" (at hover_x..z),
"step" (hover at step_x0..z0, from step_time on at step_x1..z1), "circle" (RotorPy's
ThreeDCircularTraj: circle_center_*, circle_radius_*, circle_freq_* per axis),
"lissajous" (RotorPy's TwoDLissajous: lissajous_*) or "minsnap" (RotorPy's MinSnap
through ``waypoints``, a String "x y z [yaw]; x y z [yaw]; ...": numbers separated by
spaces or commas, waypoints by semicolons, yaw (rad) on every waypoint or on none,
then 0; segment times |p_i+1 - p_i| / minsnap_v_avg). Yaw is the constant ``yaw``
except for "minsnap". Defaults are RotorPy's (the min-snap waypoints are those of
rotorpy/trajectories/minsnap.py's example).
"""

from math import pi

from astftsmc import trajectories
from astftsmc.fmu_support import DeclaredSlave, not_one_of
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.variables import String

KINDS = ("hover", "step", "circle", "lissajous", "minsnap")
#: rotorpy/trajectories/minsnap.py's example waypoints
EXAMPLE_WAYPOINTS = "0 0 0; 1 0 0.25; 1 1 0.5; 0 1 1; 0 2 1.25; 2 2 1.5"
_LISSAJOUS = (("A", 1.0, "amplitude on x", "m"), ("B", 1.0, "amplitude on y", "m"),
              ("a", 1.0, "angular frequency on x", "rad/s"),
              ("b", 1.0, "angular frequency on y", "rad/s"),
              ("delta", 0.0, "phase of x", "rad"), ("x_offset", 0.0, "x offset", "m"),
              ("y_offset", 0.0, "y offset", "m"), ("height", 0.0, "constant z", "m"))
_DESCRIPTIONS = ("reference position", "reference velocity", "reference acceleration",
                 "reference jerk", "reference snap")


class Trajectory(DeclaredSlave):
    author = "astftsmc-fmi"
    description = ("Reference trajectory (hover, step, circle, Lissajous, minimum snap "
                   "through waypoints) with derivatives up to snap, as RotorPy's")
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=20.0, step_size=1e-3)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.parameter("kind", "hover", "the trajectory: " + ", ".join(
            f'"{k}"' for k in KINDS), kind=String)
        self.parameter("yaw", 0.0, "constant yaw of every kind but minsnap", "rad")
        self._vector("hover_", "", (0.0, 0.0, 0.0), "hover position {}", "m")
        self.parameter("step_time", 1.0, "time of the step", "s")
        self._vector("step_", "0", (0.0, 0.0, 0.0), "position {} before the step", "m")
        self._vector("step_", "1", (1.0, 0.0, 0.0), "position {} from the step on", "m")
        self._vector("circle_center_", "", (0.0, 0.0, 0.0), "circle centre {}", "m")
        self._vector("circle_radius_", "", (1.0, 1.0, 1.0), "circle amplitude on {}",
                     "m")
        self._vector("circle_freq_", "", (0.2, 0.2, 0.2), "circle frequency on {}", "Hz")
        for name, value, text, unit in _LISSAJOUS:
            self.parameter(f"lissajous_{name}", value, f"Lissajous {text}", unit)
        self.parameter("waypoints", EXAMPLE_WAYPOINTS, 'minsnap waypoints: "x y z [yaw]; '
                       '..." (m, rad; yaw on all or none)', kind=String)
        self.parameter("minsnap_v_avg", 1.0, "average speed: segment times", "m/s")
        self.parameter("minsnap_v_max", 3.0, "bound on each axis' velocity at each "
                       "segment's middle", "m/s")
        self.parameter("minsnap_yaw_rate_max", 2 * pi, "bound on the yaw rate at each "
                       "segment's middle", "rad/s")
        self._vector("minsnap_v", "_start", (0.0, 0.0, 0.0), "start velocity {}", "m/s")
        self._vector("minsnap_v", "_end", (0.0, 0.0, 0.0), "end velocity {}", "m/s")
        for i, name in enumerate(trajectories.OUTPUTS):
            if i < 15:
                unit = trajectories.ORDERS[i // 3][2]
                text = f"{_DESCRIPTIONS[i // 3]} {name[-5]}"
            else:
                unit, text = ("rad", "rad/s", "rad/s2")[i - 15], \
                    ("yaw", "yaw rate", "yaw acceleration")[i - 15]
                text = f"reference {text}"
            self.declare(name, "output", text, unit, vector_index=i)
        self._time = 0.0
        self._function = None    # fixed at the end of initialization
        self._outputs = None     # (time, output_vector() at that time)
        self._draft = None       # (parameter values, their function) before that

    def _vector(self, prefix, suffix, values, text, unit):
        for axis, value in zip("xyz", values):
            self.parameter(f"{prefix}{axis}{suffix}", value, text.format(axis), unit)

    def _triple(self, prefix, suffix=""):
        return tuple(getattr(self, f"{prefix}{axis}{suffix}") for axis in "xyz")

    def _build(self):
        """(the trajectory function, or None, and why not)."""
        bad = not_one_of("kind", self.kind, KINDS) or self.non_finite_parameters()
        if bad:
            return None, bad
        if self.kind == "hover":
            return trajectories.hover(self._triple("hover_"), self.yaw), []
        if self.kind == "step":
            return trajectories.step(self._triple("step_", "0"), self._triple("step_", "1"),
                                     self.step_time, self.yaw), []
        if self.kind == "circle":
            return trajectories.circle(self._triple("circle_center_"),
                                       self._triple("circle_radius_"),
                                       self._triple("circle_freq_"), self.yaw), []
        if self.kind == "lissajous":
            return trajectories.lissajous(*(getattr(self, f"lissajous_{n}")
                                            for n, *_ in _LISSAJOUS), self.yaw), []
        return self._minsnap()

    def _minsnap(self):
        try:
            points = trajectories.parse_waypoints(self.waypoints)
        except ValueError as e:
            return None, [str(e)]
        reasons = trajectories.minsnap_problems(points, self.minsnap_v_avg)
        if reasons:
            return None, reasons
        try:
            return trajectories.MinSnap(
                points, self.minsnap_v_avg, self.minsnap_v_max, self.minsnap_yaw_rate_max,
                self._triple("minsnap_v", "_start"), self._triple("minsnap_v", "_end")), []
        except ValueError as e:
            return None, [f"waypoints={self.waypoints!r}: no minimum-snap solution ({e})"]

    def output_vector(self):
        """The 18 outputs at the current time (trajectories.OUTPUTS' order)."""
        if self._function is None:      # initialization: the parameters as set
            key = tuple(v.getter() for v in self.vars.values()
                        if v.causality.name == "parameter")
            if self._draft is None or self._draft[0] != key:   # a min-snap takes ms
                self._draft = (key, self._build()[0])
            function = self._draft[1]
            return function(self._time) if function else (0.0,) * 18
        if self._outputs is None or self._outputs[0] != self._time:
            self._outputs = (self._time, self._function(self._time))
        return self._outputs[1]

    def setup_experiment(self, start_time, stop_time, tolerance):
        self._time = start_time

    def exit_initialization_mode(self):
        function, reasons = self._build()
        if reasons:
            self.refuse(reasons)
        self._function = function
        self._outputs = None

    def do_step(self, current_time, step_size):
        self._time = current_time + step_size
        return True
