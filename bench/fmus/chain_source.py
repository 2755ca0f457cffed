"""ChainSource: the benchmark's trivial pythonfmu source, y = amplitude sin(omega t).

The first link of bench/run.py's pythonfmu chain (figure C): as little Python per
step as an FMU can have, so the chain measures what a master costs around it.
"""

import math

from astftsmc.fmu_support import DeclaredSlave


class ChainSource(DeclaredSlave):
    author = "astftsmc-fmi bench"
    description = "y = amplitude sin(omega t), t the FMU's time"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.parameter("amplitude", 1.0, "amplitude of y")
        self.parameter("omega", 1.0, "angular frequency of y", "rad/s")
        self.declare("y", "output", "amplitude sin(omega t)",
                     getter=lambda: self.amplitude * math.sin(self.omega * self._time))
        self._time = 0.0

    def setup_experiment(self, start_time, stop_time, tolerance):
        self._time = start_time

    def do_step(self, current_time, step_size):
        self._time = current_time + step_size
        return True
