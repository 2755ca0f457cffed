"""CascadedPID: the everyday baseline, a cascaded attitude PID as engineers fly it.

Per axis: the angle loop commands a rate, rate_cmd = x1d' + Ka (x1d - x1); the rate
loop commands an acceleration with reference feed-forward,
a = x1d'' + Kr er + Ki integral(er), er = rate_cmd - x2; torque u = J a, no model
inversion and no disturbance observer. Gains by a documented rule
(astftsmc.baselines.pid_gains: critically damped at the ASTFTSMC surface's q per
axis), not tuned against the sliding-mode controllers. Defaults: the paper's Case 2.
Keeps the controller port contract's inputs and torques (no sliding variable and no
adaptive gains to report).
"""

from astftsmc.baselines import PIDGains
from astftsmc.control import AXES
from astftsmc.fmu_controller import ControllerSlave
from astftsmc.paper import CASE2, pid_settings
from astftsmc.step_kernels import PID_LAW
from pythonfmu.default_experiment import DefaultExperiment


class CascadedPID(ControllerSlave):
    author = "astftsmc-fmi"
    description = "Cascaded attitude PID: angle P loop, rate PI loop with feed-forward"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=20.0, step_size=1e-3)
    sliding_variable = None
    law_id = PID_LAW
    torque_dependencies = {ax: (ax, f"d{ax}", f"{ax}_ref", f"d{ax}_ref", f"dd{ax}_ref")
                           for ax in AXES}

    def __init__(self, **kwargs):
        super().__init__(CASE2.J_controller, **kwargs)
        units = dict(Ka="1/s", Kr="1/s")
        for name, value in pid_settings(CASE2)._asdict().items():
            kind = name[:2]
            self.parameter(name, value, dict(Ka="angle loop proportional gain",
                                             Kr="rate loop proportional gain",
                                             Ki="rate loop integral gain")[kind]
                           + f" for {name[3:]}", units.get(kind))
        for i, ax in enumerate(AXES):
            self.state_output(f"rate_error_integral_{ax}", i, f"integral of the {ax} "
                              "rate error", "rad")

    def freeze(self):
        return (PIDGains(**{n: getattr(self, n) for n in PIDGains._fields}),
                (self.Jxx, self.Jyy, self.Jzz))

    def start_state(self, meas):
        return (0.0, 0.0, 0.0)

    def parameter_problems(self):
        return [f"{n}={v!r} must be a non-negative gain"
                for n, v in self.freeze()[0]._asdict().items() if not v >= 0.0]
