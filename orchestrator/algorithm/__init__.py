"""The master's algorithms, one module each (as libcosim's ``algorithm/`` folder):
how time advances once the Master (:mod:`orchestrator.master`) has loaded the
components, laid out the bus and initialized them.

- :mod:`.fixed_step`: Jacobi and Gauss-Seidel on a fixed base grid with step
  multiples; its compiled loop (csrc/stepper.c) is the fast path.
"""
