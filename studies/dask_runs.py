"""Batches of runs on Dask workers, robust to workers that die.

Dask blames a worker's death on every task the worker held, the innocent queued ones
too, and on the running task when the worker's own nanny kills it (seen under load:
a nanny that fails to restart its worker closes itself and the worker with the run it
had just taken). And ``as_completed`` waits forever once no worker is left. So:

- the runs of a batch whose worker died are suspects: each runs again by itself in
  a new process on a worker (:func:`isolated`); one that ends that process is lost,
  for what it did; the others are rows of their own;
- the wait for results has a timeout, and while it finds no worker a clock runs: a
  local cluster whose nannies are all gone is started anew (its unfinished batches
  resubmitted), at most :data:`CLUSTER_RESTARTS` times; otherwise, after
  :data:`NO_WORKER_GRACE` seconds without a worker, the unfinished runs are
  recorded lost and :class:`NoWorkers` says how many.

Nothing here knows what a run is: a task is a tuple whose first item is its index.
"""

import math
import os
import time

#: Seconds without any worker after which the unfinished runs are given up (or a
#: local cluster started anew). A local worker restarts in 1 to 8 s on the 2-core
#: machine under load; a remote cluster may be scaling.
NO_WORKER_GRACE = 60.0
#: Seconds between looks at the cluster while no result arrives.
POLL = 1.0
#: How often a local cluster whose workers are all gone is started again.
CLUSTER_RESTARTS = 2
#: Batches submitted at a time per worker thread: enough that a worker never waits
#: for this loop to hand it the next (bench M, 2 workers: 17.6 % of a run's time
#: went to scheduling at 2 per thread, 4.4 % at 20, 5.4 % at 100), and few enough
#: that a campaign of any length holds only these in memory.
IN_FLIGHT_PER_THREAD = 20
#: A suspect in a process of its own is lost when its worker died this often
#: under it (which the run itself cannot have caused).
SUSPECT_DEATHS = 3


def dashboard(client):
    """The address of the cluster's Dask dashboard, or None if none is served."""
    import importlib.util
    link = client.dashboard_link if "dashboard" in (
        client.scheduler_info().get("services") or {}) else None
    if not link:
        return None
    if importlib.util.find_spec("bokeh") is None:
        link += " (its pages need bokeh, which is not installed: pip install bokeh)"
    return link


def announce_dashboard(client, announce):
    """``announce`` the cluster's dashboard address, if it serves one."""
    link = dashboard(client)
    if link and announce:
        announce(f"Dask dashboard: {link}")


class NoWorkers(RuntimeError):
    """The cluster had no worker for too long: ``lost`` unfinished runs were
    recorded lost, and no more were submitted."""

    def __init__(self, where, waited, lost):
        super().__init__(f"{where} had no worker for {waited:.0f} s: {lost} unfinished "
                         f"runs recorded lost")
        self.lost = lost


class Workers:
    """A Dask client: of the cluster at ``scheduler``, or of a local cluster of
    ``n`` single-threaded worker processes that this object owns and may start
    again. ``start`` is called once per cluster with the new client (to load code
    on the workers)."""

    def __init__(self, scheduler=None, n=2, start=None):
        self.scheduler, self.n, self.on_start = scheduler, n, start or (lambda c: None)
        self.cluster = self.client = None
        self.restarts = 0
        self.where = f"--scheduler {scheduler}" if scheduler else "the local cluster"
        self._open()

    def _open(self):
        import dask
        from dask.distributed import Client, LocalCluster
        if self.scheduler:
            self.client = Client(self.scheduler, timeout="10s")
        else:
            # a batch whose worker died is not retried by Dask (allowed-failures):
            # its runs are suspects, each run in a process of its own; Dask's
            # profiler samples the running task's stack every 10 ms, holding the GIL
            # the run needs (about 3 % of a run)
            with dask.config.set({"distributed.scheduler.allowed-failures": 0,
                                  "distributed.worker.profile.enabled": False}):
                self.cluster = LocalCluster(n_workers=self.n, threads_per_worker=1,
                                            processes=True, dashboard_address=":0")
            self.client = Client(self.cluster)
        try:
            self.on_start(self.client)
        except BaseException:
            self.close()
            raise

    def threads(self):
        """Worker threads the scheduler knows now (0 while every worker is down)."""
        try:
            return sum(self.client.nthreads().values())
        except (OSError, TimeoutError):      # the scheduler itself is unreachable
            return 0

    def gone_for_good(self):
        """Whether no local worker will come back by itself: every nanny of the
        local cluster has stopped (a remote cluster's cannot be seen from here)."""
        from distributed.core import Status
        if self.cluster is None:
            return False
        return all(w.status in (Status.closing, Status.closed, Status.failed)
                   for w in self.cluster.workers.values())

    def restart(self):
        """Start the local cluster anew; False for a remote one or when it has been
        started :data:`CLUSTER_RESTARTS` times already."""
        if self.cluster is None or self.restarts >= CLUSTER_RESTARTS:
            return False
        self.restarts += 1
        self.close()
        self._open()
        return True

    def close(self):
        if self.client is not None:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def batch_size(runs, threads, per_thread, largest):
    """Runs per task: about ``per_thread`` tasks per worker thread, at most
    ``largest`` runs each."""
    return max(1, min(largest, math.ceil(runs / (max(1, threads) * per_thread))))


class RunDied(RuntimeError):
    """A run in a process of its own ended that process without a result."""


#: A run in a process of its own, on a worker: reads (function, batch) pickled from
#: the file argv[1], writes function(batch) pickled to argv[2], and leaves without
#: the interpreter's teardown (orchestrator.slave.exit_without_teardown).
_CHILD = """
import pickle, sys
with open(sys.argv[1], "rb") as f:
    function, batch = pickle.load(f)
result = function(batch)
with open(sys.argv[2] + ".tmp", "wb") as f:
    pickle.dump(result, f)
import os
os.replace(sys.argv[2] + ".tmp", sys.argv[2])
from orchestrator.slave import exit_without_teardown
exit_without_teardown(0)
"""


def isolated(function, batch, timeout=None):
    """``function(batch)`` in a new Python process (on the worker that calls this):
    a run that ends its process (a crash in an FMU, os._exit) ends only that one,
    and says how (:class:`RunDied`), so that no other run is blamed for it."""
    import pickle
    import signal
    import subprocess
    import sys
    import tempfile
    from pathlib import Path
    root = str(Path(__file__).resolve().parent.parent)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [root] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]))
    with tempfile.TemporaryDirectory(prefix="astftsmc-run-") as folder:
        task, result = Path(folder) / "task.pickle", Path(folder) / "result.pickle"
        task.write_bytes(pickle.dumps((function, batch)))
        try:
            done = subprocess.run([sys.executable, "-c", _CHILD, task, result], env=env,
                                  stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                  stderr=subprocess.PIPE, timeout=timeout)
        except subprocess.TimeoutExpired:
            raise RunDied(f"it ran over {timeout:g} s in a process of its own and was "
                          f"killed") from None
        if result.exists():
            return pickle.loads(result.read_bytes())
        code = done.returncode
        how = (f"signal {signal.Signals(-code).name}" if code < 0 else
               f"exit status {code}")
        last = (done.stderr.decode(errors="replace").strip().splitlines() or [""])[-1]
        raise RunDied(f"it ended its own process ({how}) when run alone"
                      + (f": {last[:200]}" if last else ""))


class BatchRunner:
    """Runs batches of tasks through ``function(batch) -> rows`` on ``workers``,
    giving every row to ``emit``: ``lost(task, why)`` and ``failed(task, why)`` make
    the row of a task that returned none. At most ``window`` batches are submitted
    at a time, so the batches may come from a generator of any length.

    A batch whose worker died is not retried as it is: each of its runs is a
    suspect, run by itself in a process of its own on a worker (:func:`isolated`),
    so a run that kills its process is lost by what it did, never by what Dask
    blames (a worker killed by its nanny, a queued batch's neighbour)."""

    def __init__(self, workers, function, emit, lost, failed, announce, window=None,
                 timeout=None):
        self.workers, self.function, self.emit = workers, function, emit
        self.lost, self.failed, self.announce = lost, failed, announce
        self.window = window or IN_FLIGHT_PER_THREAD * max(1, workers.threads()) + 2
        self.timeout = timeout        # s a suspect may run in its own process
        self.pending = {}             # future -> (its batch, deaths of its workers)
        self.since = None             # when the cluster was first seen without worker

    def run(self, batches):
        """Every batch of the iterator ``batches`` run, its rows emitted."""
        from dask.distributed import wait
        batches = iter(batches)
        more = True
        while True:
            while more and sum(d is None for _, d in self.pending.values()) < self.window:
                batch = next(batches, None)
                more = batch is not None
                if more:
                    self._submit(batch)
            if not self.pending:
                return
            try:
                done, _ = wait(list(self.pending), timeout=POLL,
                               return_when="FIRST_COMPLETED")
            except TimeoutError:
                self._watch()
                continue
            self.since = None
            for future in done:
                self._collect(future)

    def _submit(self, batch, deaths=None):
        """A batch (``deaths`` None), or a suspect alone in its own process whose
        workers died ``deaths`` times under it."""
        if deaths is None:
            future = self.workers.client.submit(self.function, batch, pure=False)
        else:
            future = self.workers.client.submit(isolated, self.function, batch,
                                                self.timeout, pure=False)
        self.pending[future] = batch, deaths

    def _collect(self, future):
        from distributed.scheduler import KilledWorker
        batch, deaths = self.pending.pop(future)
        rows = []
        try:
            rows = future.result(timeout=POLL)
        except TimeoutError:
            # done a moment ago, but its result was on a worker that has died since:
            # Dask computes it again when it has a worker, and the watch goes on
            self.pending[future] = batch, deaths
            return
        except KilledWorker as e:
            if deaths is None:                   # each run a suspect
                for task in batch:
                    self._submit([task], 0)
            elif deaths + 1 < SUSPECT_DEATHS:    # a worker died under a run in its
                self._submit(batch, deaths + 1)  # own process: not the run's doing
            else:
                rows = [self.lost(batch[0], f"its worker died {SUSPECT_DEATHS} times "
                                  f"while it ran in a process of its own: "
                                  + " ".join(str(e).split()))]
        except RunDied as e:
            rows = [self.lost(batch[0], str(e))]
        except Exception as e:  # noqa: BLE001 - the run's row says what happened
            why = f"{type(e).__name__}: " + " ".join(str(e).split())
            rows = [self.failed(task, why) for task in batch]
        future.release()
        for row in rows:
            self.emit(row)

    def _watch(self):
        """No result for a while: is there a worker left?"""
        if self.workers.threads():
            self.since = None
            return
        now = time.monotonic()
        self.since = self.since or now
        waited = now - self.since
        if not (self.workers.gone_for_good() or waited > NO_WORKER_GRACE):
            return
        unfinished = list(self.pending.values())
        self.pending = {}
        if self.workers.restart():
            self.announce(f"{self.workers.where} lost every worker: started it again, "
                          f"{sum(len(b) for b, _ in unfinished)} unfinished runs "
                          f"submitted again")
            self.since = None
            for batch, deaths in unfinished:
                self._submit(batch, deaths)
            return
        tasks = [t for b, _ in unfinished for t in b]
        for task in tasks:
            self.emit(self.lost(task, f"no worker was left on {self.workers.where} "
                                      f"for {waited:.0f} s"))
        raise NoWorkers(self.workers.where, waited, len(tasks))
