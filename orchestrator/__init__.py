"""Co-simulation of FMI 2.0 and 3.0 co-simulation FMUs on FMPy's FMU2Slave and
FMU3Slave.

Seams, after FMPy and libcosim: :mod:`orchestrator.slave` wraps one FMU instance
(loading, typed access by name, status checks that carry the FMU's own log messages).
The system description, the master algorithm, recording and the command line build on
it.
"""
