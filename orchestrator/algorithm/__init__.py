"""The master's algorithms, one module each (as libcosim's ``algorithm/`` folder):
how time advances once the Master (:mod:`orchestrator.master`) has loaded the
components, laid out the bus and initialized them.

- :mod:`.fixed_step`: Jacobi and Gauss-Seidel on a fixed base grid with step
  multiples; its compiled loop (csrc/stepper.c) is the fast path.
- :mod:`.step_control`: error-controlled steps by step doubling with FMU-state
  rollback.
- :mod:`.real_time`: pacing of the communication points to the wall clock
  (``run --real-time [FACTOR]``), with the lateness of each point.

Algebraic loops are solved within an instant by :mod:`orchestrator.loops`, an
operation each algorithm runs after its exchange.
"""
