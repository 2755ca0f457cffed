"""ChainGain: the benchmark's trivial pythonfmu gain, y = k u within the instant.

A feedthrough link of bench/run.py's pythonfmu chain (figure C).
"""

from astftsmc.fmu_support import DeclaredSlave


class ChainGain(DeclaredSlave):
    author = "astftsmc-fmi bench"
    description = "y = k u, direct feedthrough"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.parameter("k", 2.0, "y = k u")
        self.declare("u", "input", "input", start=0.0)
        self.declare("y", "output", "k u, same instant", depends_on=("u",),
                     getter=lambda: self.k * self.u)

    def do_step(self, current_time, step_size):
        return True
