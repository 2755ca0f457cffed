"""pythonfmu 0.7.0's names on pythonfmu3's Fmi3Slave: what lets one of our FMU classes
(written against ``pythonfmu``) run under pythonfmu3's FMI 3.0 binary unchanged.

fmus/pythonfmu3_build.py bundles this module into an FMI 3.0 FMU's equations package
and rewrites the package's and the FMU script's ``from pythonfmu... import`` lines to
import from it. Real is Float64, Integer Int32 (pythonfmu3 0.3.4 has no other 32-bit
type); Boolean and String keep their names; the FMI 2.0 enums are the FMI 3.0 ones,
whose members have the same names. The FMI 3.0 calls land on the FMI 2.0 methods our
slaves override (get_real and set_real carry DeclaredSlave's fast paths), and the
FMI 2.0 methods' defaults are pythonfmu3's.
"""

from pythonfmu3 import Fmi3Slave, variables
from pythonfmu3.default_experiment import DefaultExperiment  # noqa: F401
from pythonfmu3.enums import Fmi3Causality as Fmi2Causality  # noqa: F401
from pythonfmu3.enums import Fmi3Status as Fmi2Status  # noqa: F401
from pythonfmu3.enums import Fmi3Variability as Fmi2Variability  # noqa: F401
from pythonfmu3.fmi3slave import Fmi3SlaveBase


def _fmi2_named(fmi3_type):
    """``fmi3_type`` called as pythonfmu 0.7.0 calls its variable types."""
    def __init__(self, name, causality=None, description=None, variability=None,
                 getter=None, setter=None, **kwargs):
        fmi3_type.__init__(self, name, causality=causality, description=description,
                           variability=variability, getter=getter, setter=setter,
                           **kwargs)
    return type(fmi3_type.__name__, (fmi3_type,), {"__init__": __init__})


Real = _fmi2_named(variables.Float64)
Integer = _fmi2_named(variables.Int32)
Boolean = _fmi2_named(variables.Boolean)
String = _fmi2_named(variables.String)


class Fmi2Slave(Fmi3Slave):
    """Fmi3Slave with pythonfmu 0.7.0's method names."""

    def get_real(self, vrs):
        return Fmi3SlaveBase.get_float64(self, vrs)

    def set_real(self, vrs, values):
        Fmi3SlaveBase.set_float64(self, vrs, values)

    def get_integer(self, vrs):
        return Fmi3SlaveBase.get_int32(self, vrs)

    def set_integer(self, vrs, values):
        Fmi3SlaveBase.set_int32(self, vrs, values)

    def get_float64(self, vrs):
        return self.get_real(vrs)

    def set_float64(self, vrs, values):
        self.set_real(vrs, values)

    def get_int32(self, vrs):
        return self.get_integer(vrs)

    def set_int32(self, vrs, values):
        self.set_integer(vrs, values)

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        """FMI 3.0 passes the start time only (pythonfmu3 calls this with it)."""
