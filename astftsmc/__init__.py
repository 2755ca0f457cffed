"""Observer-based ASTFTSMC quadrotor attitude control: the mathematics, once.

Modules, one concept each (section numbers refer to ``docs/mathematics.md``, the
mathematics as implemented; the FMUs' ports are ``docs/ports.md``):

- :mod:`astftsmc.sig`        the odd power ``sig(y)^p`` and ``sign``
- :mod:`astftsmc.dynamics`   the attitude plant, paper eqs. 1-5 (section 1)
- :mod:`astftsmc.observer`   the finite-time disturbance observer, eq. 6 (section 2)
- :mod:`astftsmc.control`    sliding surface, control law, super-twisting and gain
  adaptation, eqs. 7-11 (section 3)
- :mod:`astftsmc.signals`    reference and disturbance signals as pure functions of time
- :mod:`astftsmc.paper`      the paper's parameter sets and result tables (section 5)
- :mod:`astftsmc.reference_sim` the monolithic closed-loop reference simulator
- :mod:`astftsmc.step_kernels` each FMU's communication step and outputs as one function
- :mod:`astftsmc.compiled`   their C99 twin (``csrc/``): build, load, ctypes binding

The per-step functions take and return plain floats (tuples of floats): no numpy, no
allocation beyond the returned tuple, so the FMUs need nothing but Python and the
functions can be compiled later without changing a result.
"""

__version__ = "0.1.0"
