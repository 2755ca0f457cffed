"""Batches of runs on Dask workers, robust to workers that die.

Dask blames a worker's death on every task the worker held, the innocent queued ones
too, and ``as_completed`` waits forever once no worker is left (a local cluster whose
nanny fails to restart its worker under load; a remote cluster whose workers are
gone). So the runs of a batch that killed its workers are suspects, run again alone
one after another: the one that kills again is lost, the others are rows of their
own. The wait for results has a timeout; while it finds no worker, a clock runs: a
local cluster whose workers are gone is started anew (its unfinished batches
resubmitted), at most :data:`CLUSTER_RESTARTS` times; otherwise, after
:data:`NO_WORKER_GRACE` seconds without a worker, the unfinished runs are recorded
lost and :class:`NoWorkers` says how many.

Nothing here knows what a run is: a task is a tuple whose first item is its index.
"""

import math
import time

#: Seconds without any worker after which the unfinished runs are given up (or a
#: local cluster started anew). A local worker restarts in 1 to 8 s on the 2-core
#: machine under load; a remote cluster may be scaling.
NO_WORKER_GRACE = 60.0
#: Seconds between looks at the cluster while no result arrives.
POLL = 1.0
#: How often a local cluster whose workers are all gone is started again.
CLUSTER_RESTARTS = 2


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
            # a run whose worker died runs again once, then counts as killing it
            # (allowed-failures); Dask's profiler samples the running task's stack
            # every 10 ms, holding the GIL the run needs (about 3 % of a run)
            with dask.config.set({"distributed.scheduler.allowed-failures": 1,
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


class BatchRunner:
    """Runs batches of tasks through ``function(batch) -> rows`` on ``workers``,
    giving every row to ``emit``: ``lost(task, why)`` and ``failed(task, why)`` make
    the row of a task that returned none. At most ``window`` batches are submitted
    at a time, so the batches may come from a generator of any length."""

    def __init__(self, workers, function, emit, lost, failed, announce, window=None):
        self.workers, self.function, self.emit = workers, function, emit
        self.lost, self.failed, self.announce = lost, failed, announce
        self.window = window or 2 * max(1, workers.threads()) + 2
        self.pending = {}             # future -> (its batch, run alone?)
        self.suspects = []            # tasks of batches that killed their workers
        self.since = None             # when the cluster was first seen without worker

    def run(self, batches):
        """Every batch of the iterator ``batches`` run, its rows emitted."""
        from dask.distributed import wait
        batches = iter(batches)
        more = True
        while True:
            while more and sum(not a for _, a in self.pending.values()) < self.window:
                batch = next(batches, None)
                more = batch is not None
                if more:
                    self._submit(batch)
            if self.suspects and not any(a for _, a in self.pending.values()):
                self._submit([self.suspects.pop(0)], alone=True)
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

    def _submit(self, batch, alone=False):
        future = self.workers.client.submit(self.function, batch, pure=False)
        self.pending[future] = batch, alone

    def _collect(self, future):
        from distributed.scheduler import KilledWorker
        batch, alone = self.pending.pop(future)
        try:
            rows = future.result()
        except KilledWorker as e:
            if alone:
                rows = [self.lost(batch[0], "its worker died more often than the "
                                  "scheduler retries: " + " ".join(str(e).split()))]
            else:
                rows, self.suspects = [], self.suspects + batch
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
            for batch, alone in unfinished:
                self._submit(batch, alone)
            return
        tasks = [t for b, _ in unfinished for t in b] + self.suspects
        self.suspects = []
        for task in tasks:
            self.emit(self.lost(task, f"no worker was left on {self.workers.where} "
                                      f"for {waited:.0f} s"))
        raise NoWorkers(self.workers.where, waited, len(tasks))
