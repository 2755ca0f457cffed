"""The fixed-step algorithm: Jacobi and Gauss-Seidel on the base grid.

- Jacobi steps every due component from the values of t_k; Gauss-Seidel steps them
  one after another in the order of the walk's first reads (or the user's), each
  seeing the outputs that components before it already produced for t_k+1. As it
  sets all of a component's inputs (but those of input tables) before its step, an
  input that no output reads within the instant is set there, with the others in
  one call, rather than at the exchange (``Master.defer_sets``): the values at each
  doStep are the same.
- A component with step multiple m steps every m base steps over m H, from t_k with
  k a multiple of m; its inputs are set only at its own communication points (held in
  between) and its outputs change only when it steps.
- Paced in real time (:mod:`.real_time`), every point waits for the wall clock.
- Each base step runs a list of prepared calls (:mod:`orchestrator.exchange`)
  compiled once per pattern of due components, without the gets and sets that would
  move the very same values again. The compiled loop (csrc/stepper.c) runs those
  lists in C: the fast path; the Python loop is its readable reference, and runs
  the systems the C loop does not take (ports of types other than Real/Float64 and
  Integer/Int32: Boolean, String, Float32, the 8/16/64-bit and unsigned integers,
  Binary, FMI 3.0 Enumerations).

:class:`FixedStep` is the Master's part that steps: it works on what
:meth:`orchestrator.master.Master._plan` laid out (the bus, the prepared
operations, the grid, the recorder).
"""

import ctypes
import math
from ctypes import POINTER, c_double, c_int

from .. import stepper
from ..errors import MasterError
from ..exchange import _merge_adjacent_sets, _Set, _Step, _c_longs
from ..slave import FMUError


class FixedStep:
    """Jacobi and Gauss-Seidel stepping of a planned Master (a mixin of it)."""

    def _schedule(self, due, stale, unsynced):
        """(operations, stale, unsynced) of a base step in which the components in
        ``due`` step, from the symbolic state at its start: the bus slots that may
        no longer hold their output's value, and the inputs that may no longer hold
        their source's slot."""
        stale, unsynced, ops = set(stale), set(unsynced), []
        exp = self.system.experiment

        def get(blocks):
            for ports, op in blocks:
                if ports & stale:
                    ops.append(op)
                    stale.difference_update(ports)
                    for port in ports:
                        unsynced.update(self.feeds.get(port, ()))

        def set_(blocks, now=True):
            for ports, op in blocks:
                if ports & unsynced and (now or not ports <= self.set_before_step
                                         or any(self.affects[p] for p in ports)):
                    ops.append(op)
                    unsynced.difference_update(ports)
                    for port in ports:
                        stale.update(self.affects[port])

        def step(name):
            ops.append(self.step_ops[name])
            stale.update(self.reads_of[name])

        if exp.algorithm == "gauss-seidel":
            for name in self.order:
                if name in due:
                    set_(self.all_input_ops[name])
                    step(name)
                    get(self.all_output_ops[name])
        else:
            for name in self.system.components:
                if name in due:
                    step(name)
        if self.table_ops:              # the tables' values of the point reached
            ops.extend(self.table_ops)
            unsynced.update(self.table_feeds)
        if exp.feedthrough:
            # Gauss-Seidel sets a component's inputs (but those of tables) before it
            # steps: an input that no output reads within the instant (the plant's
            # torque) can wait for that set, and moves there in one call with the rest
            lazy = self.defer_sets and exp.algorithm == "gauss-seidel"
            for kind, name, blocks in self.exchange_ops:
                if kind == "get":
                    get(blocks)
                elif name in due:
                    set_(blocks, now=not lazy)
            for _, _, blocks in self.unplanned_ops:
                get(blocks)
        else:
            # every output first (the recorded ones too: what libcosim's observer
            # sees), then every input: no feedthrough
            for kind, name, blocks in self.exchange_ops:
                if kind == "get":
                    get(blocks)
            for _, _, blocks in self.unplanned_ops:
                get(blocks)
            for kind, name, blocks in self.exchange_ops:
                if kind == "set" and name in due:
                    set_(blocks)
        return _merge_adjacent_sets(ops), frozenset(stale), frozenset(unsynced)


    def _schedules(self):
        """(the first base step's schedule, advance): a schedule is [operations, key
        of the next, the next schedule once known]; advance(schedule) gives the next,
        compiling it the first time."""
        period = math.lcm(*self.multiple.values())
        due_at = [frozenset(n for n, m in self.multiple.items() if (r + 1) % m == 0)
                  for r in range(period)]
        schedules = {}          # (k mod period, state) -> [ops, key, next schedule]

        def schedule(residue, stale, unsynced):
            key = (residue, stale, unsynced)
            if key not in schedules:
                ops, *after = self._schedule(due_at[residue], stale, unsynced)
                ops += tuple(self.loop_ops)     # algebraic loops solved last
                schedules[key] = [ops, ((residue + 1) % period, *after), None]
            return schedules[key]

        def advance(entry):
            if entry[2] is None:
                entry[2] = schedule(*entry[1])
            return entry[2]

        # after initialization every slot and input is current
        return schedule(0, frozenset(), frozenset()), advance

    def _loop(self):
        first, advance = self._schedules()
        library = stepper.library() if self.compiled_loop else None
        chain = self._compiled_chain(first, advance) if library else None
        if self.pacer is not None:      # the wall clock starts with the first step
            self.pacer.start()
        if chain is None:
            self.loop_used = "python"
            self._loop_python(first, advance)
        else:
            self.loop_used = "compiled"
            self._loop_compiled(library, *chain)

    def _loop_python(self, current, advance):
        """The readable reference of the step loop (csrc/stepper.c is its twin)."""
        grid = self.grid
        sample, progress, every = self.recorder.sample, self.progress, self.progress_every
        record_every, last = self.system.record_interval, grid.n_steps
        real = memoryview(self.bus.arrays["Real"])      # sum() of it: the fastest test
        for k in range(grid.n_steps):
            if self.stop_requested:
                raise MasterError(f"{self.stop_requested} at t={grid.time(k):.9g} s")
            ops = current[0]
            try:
                for op in ops:
                    op.run(k)
            except FMUError as e:
                if e.terminate_request and e.completed:
                    self._finish_terminated_step(k, ops[ops.index(op) + 1:], e)
                raise
            self.time = grid.time(k + 1)
            total = sum(real)
            if total - total != 0.0:            # a NaN or an inf somewhere (or overflow)
                self._refuse_non_finite()
            if (k + 1) % record_every == 0 or k + 1 == last:
                sample(self.time)
            if progress and ((k + 1) % every == 0 or k + 1 == grid.n_steps):
                progress(k + 1, grid.n_steps)
            if self.pacer is not None:
                self.pacer.pace(self.time, self._stopping)
            current = advance(current)

    def _finish_terminated_step(self, k, rest, request):
        """Base step k after ``request``, a component's request to terminate once it
        completed its step: the rest of the step's calls run (none into a component
        that asked to terminate, which FMI allows only to be read), the row of the
        point is recorded, and the run ends with the request, at that point."""
        stopped = {request.component}
        for op in rest:
            if isinstance(op, (_Set, _Step)) and op.slave.name in stopped:
                continue
            try:
                op.run(k)
            except FMUError as e:
                if not (e.terminate_request and e.completed):
                    raise
                stopped.add(e.component)
        self.time = self.grid.time(k + 1)
        self._refuse_non_finite()
        self.recorder.sample(self.time)
        request.reached = self.time         # the point, as the grid counts it
        raise request

    # -- the compiled step loop -----------------------------------------------------

    def _compiled_chain(self, first, advance, limit=4096):
        """The schedules from ``first`` on, until they repeat, as the C loop's
        arrays: (entries, C schedules, what they point to); None if an operation is
        one the C loop does not take (ports of types other than Real/Float64 and
        Integer/Int32: Boolean, String and FMI 3.0's other types, transformed or
        mixed-type Integer sets) or the schedules do not repeat within ``limit``."""
        if any(kind not in ("Real", "Integer") for kind, _ in self.slot.values()):
            return None
        entries, index = [], {}
        entry = first
        while id(entry) not in index:
            if len(entries) == limit:
                return None
            index[id(entry)] = len(entries)
            entries.append(entry)
            entry = advance(entry)
        keep = []
        schedules = (stepper.Schedule * len(entries))()
        for i, e in enumerate(entries):
            ops = [op.c_op(keep) for op in e[0]]
            if any(op is None for op in ops):
                return None
            array = (stepper.Op * max(len(ops), 1))(*ops)
            keep.append(array)
            schedules[i].ops = array
            schedules[i].n_ops = len(ops)
            schedules[i].next = index[id(e[2])]
        return entries, schedules, keep

    def _loop_compiled(self, library, entries, schedules, keep):
        """The step loop in C, a chunk of ``progress_every`` steps per call; back in
        Python between chunks (signals, progress) and at any status but fmi2OK."""
        grid, rec = self.grid, self.recorder
        real, integer = self.bus.arrays["Real"], self.bus.arrays["Integer"]
        columns = {"Real": ([], []), "Integer": ([], [])}
        for column, (kind, i) in enumerate(self.record_slots, start=1):
            columns[kind][0].append(i)
            columns[kind][1].append(column)
        run = stepper.Run(
            start_ticks=grid.start_ticks, step_ticks=grid.step_ticks,
            real_bus=real.ctypes.data_as(POINTER(c_double)), n_real=len(real),
            int_bus=integer.ctypes.data_as(POINTER(c_int)),
            rows=rec.buffer.ctypes.data_as(POINTER(c_double)),
            n_columns=rec.buffer.shape[1],
            record_real=_c_longs(columns["Real"][0], keep),
            record_real_column=_c_longs(columns["Real"][1], keep),
            n_record_real=len(columns["Real"][0]),
            record_int=_c_longs(columns["Integer"][0], keep),
            record_int_column=_c_longs(columns["Integer"][1], keep),
            n_record_int=len(columns["Integer"][0]),
            record_every=self.system.record_interval, n_steps=grid.n_steps)
        current, k, op = c_int(0), ctypes.c_long(0), c_int(0)
        row = ctypes.c_long(rec.held)
        refs = [ctypes.byref(x) for x in (run, current, k, op, row)]
        n, every = grid.n_steps, self.progress_every
        while k.value < n:
            if self.stop_requested:
                raise MasterError(f"{self.stop_requested} at t={grid.time(k.value):.9g} s")
            status = library.stepper_run_steps(refs[0], schedules, refs[1], refs[2],
                                               self._chunk_end(k.value), refs[3], refs[4])
            self.time = grid.time(k.value)
            rec.added(row.value - rec.held)    # a full buffer goes to the sinks
            row.value = rec.held
            if status == stepper.NON_FINITE:      # C found one with isfinite()
                self.time = grid.time(k.value + 1)
                self._refuse_non_finite()
                raise MasterError(f"a non-finite output at t={self.time:.9g} s")
            if status:
                ops = entries[current.value][0]
                try:
                    self._compiled_status(status, ops[op.value], k.value)
                except FMUError as e:
                    if e.terminate_request and e.completed:
                        self._finish_terminated_step(k.value, ops[op.value + 1:], e)
                    raise
                op.value += 1          # a warning, logged: the call ran, go on
                continue
            for slave in self.slaves.values():
                slave.time = self.time
                if slave.messages:
                    slave.check(0, "an FMI call")
            if self.progress:
                self.progress(k.value, n)
            if self.pacer is not None:
                self.pacer.pace(self.time, self._stopping)

    def _stopping(self):
        return self.stop_requested is not None

    def _chunk_end(self, k):
        """Where the C loop's call from base step ``k`` ends: at the next progress
        point, or the last, or before it records more rows than the buffer has
        room for (the room-th next multiple of the recording interval); paced in
        real time, one step."""
        if self.pacer is not None:
            return k + 1
        every, n = self.system.record_interval, self.grid.n_steps
        return min(n, (k // self.progress_every + 1) * self.progress_every,
                   (k // every + self.recorder.room) * every)

    def _compiled_status(self, status, op, k):
        """Report the FMI status the C loop stopped at, as the Python loop would:
        raises, or returns for a warning (logged)."""
        if isinstance(op, _Step):
            op.slave.time = self.grid.time(k + 1 - op.m)
            op.slave.step_status(max(status, 0), self.grid.time(k + 1))
        else:
            op.slave.check(status, op.call)
