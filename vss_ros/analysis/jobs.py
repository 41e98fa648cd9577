"""Where the analysis's fits run: ``fit_jobs`` maps independent fits (``run_job``) over
forked processes on this machine, or over a Dask cluster (a local one bound to 127.0.0.1, or
the scheduler the user names); the fits are deterministic, so the answer is the same wherever
they run."""
from __future__ import annotations

import math

from vss_ros.analysis.output_error import CANDIDATES, Fit, OutputErrorModel


def run_job(model: OutputErrorModel, specs: dict, job: tuple) -> Fit:
    """One fit of the analysis (a task of ``fit_jobs``): ``('single', cause, kw, dw, xw)``,
    the candidate ``cause`` from the nominal walls; ``('pair', {a: va, b: vb}, main, kw, dw,
    xw)``, two causes together from a single cause's walls (``main`` the one that explains
    more alone). A fit that fails comes back as failed, with its reason."""
    kind, what, *rest = job
    if kind == 'single':
        return model.fit(what, specs, *rest)
    main, kw, dw, xw = rest
    try:
        mix, kw, dw, xw = model.fit_mix(dict(what), specs, kw, dw, 'train', xw0=xw)
        mse_train = model.mse(mix, kw, dw, 'train', xw)
        mse_test, share = model.score(mix, kw, dw, xw)
        if not math.isfinite(mse_test):
            raise FloatingPointError('the simulated output is not finite')
    except Exception as exc:   # noqa: BLE001 - a failed pair is not a cause
        return Fit(cause=main, value=None, kw=kw, dw=dw, mse_train=math.inf,
                   mse_test=math.inf, xw=xw, failed=f'{type(exc).__name__}: {exc}'[:200])
    value = mix.pop(main)
    return Fit(cause=main, value=value, kw=kw, dw=dw, mse_train=mse_train, mse_test=mse_test,
               second=mix, xw=xw, input_share=share)


_POOL_STATE: dict = {}


def _pool_job(job: tuple) -> Fit:
    return run_job(_POOL_STATE['model'], _POOL_STATE['specs'], job)


def _shippable(model: OutputErrorModel) -> OutputErrorModel:
    """The model without the recordings' raw bag data (not needed by the fits)."""
    import copy
    m = copy.copy(model)
    m.exps = [copy.copy(e) for e in model.exps]
    for e in m.exps:
        e.data = None
    return m


def scheduler_address(scheduler: str | None) -> str | None:
    """The Dask scheduler the fits go to: ``scheduler``, else Dask's configured one
    (``scheduler-address``, e.g. ``DASK_SCHEDULER_ADDRESS``), else None (local processes)."""
    if scheduler:
        return scheduler
    try:
        import dask
    except ImportError:
        return None
    return dask.config.get('scheduler-address', None)


def local_cluster(workers: int | None = None):
    """A Dask cluster of worker processes on this machine, bound to 127.0.0.1 only (no
    dashboard): what ``--scheduler local`` starts."""
    import os

    from distributed import LocalCluster
    return LocalCluster(n_workers=workers or min(len(CANDIDATES), os.cpu_count() or 1),
                        threads_per_worker=1, processes=True, host='127.0.0.1',
                        dashboard_address=None)


class DaskPool:
    """A Dask client for one analysis, the model shipped to the workers once."""

    def __init__(self, address: str, workers: int | None) -> None:
        from distributed import Client
        self.cluster = local_cluster(workers) if address == 'local' else None
        self.client = Client(self.cluster if self.cluster is not None else address)
        self.models: dict = {}

    def map(self, model, specs, jobs: list[tuple]) -> list[Fit]:
        if id(model) not in self.models:
            self.models[id(model)] = (model, self.client.scatter(_shippable(model),
                                                                 broadcast=True))
        m = self.models[id(model)][1]
        futures = [self.client.submit(run_job, m, specs, job, pure=False) for job in jobs]
        out = []
        for job, f in zip(jobs, futures):
            try:
                out.append(f.result())
            except Exception as exc:   # noqa: BLE001 - a lost task is a failed fit
                out.append(Fit(cause=job[1] if job[0] == 'single' else job[2], value=None,
                               kw=job[-3], dw=job[-2], mse_train=math.inf, mse_test=math.inf,
                               xw=job[-1], failed=f'{type(exc).__name__}: {exc}'[:200]))
        return out

    def close(self) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def fit_jobs(model, specs, jobs: list[tuple], workers: int | None = None,
             scheduler=None) -> list[Fit]:
    """Run the analysis's fits (``run_job``), in order: on a Dask cluster when ``scheduler``
    is one (a ``DaskPool``), else in ``workers`` forked processes (default: the CPU count; 1:
    here). The fits are deterministic: the answer is the same wherever they run."""
    import multiprocessing as mp
    import os
    if isinstance(scheduler, DaskPool):
        return scheduler.map(model, specs, jobs)
    workers = min(workers or os.cpu_count() or 1, len(jobs))
    if workers <= 1 or 'fork' not in mp.get_all_start_methods():
        return [run_job(model, specs, job) for job in jobs]
    _POOL_STATE.update(model=model, specs=specs)
    try:
        with mp.get_context('fork').Pool(workers) as pool:
            return pool.map(_pool_job, jobs, chunksize=1)
    finally:
        _POOL_STATE.clear()

