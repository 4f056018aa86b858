"""Many trials: one file's unit of work, the plan of a batch, the process pool, folder locks and
Dask.

- :mod:`.work`: one trial file -> its outputs (:func:`~.work.process_file`), for ``tcpe run``
  and every worker;
- :mod:`.runner`: a batch planned, run in workers or on Dask, and pooled;
- :mod:`.pool`, :mod:`.locks`, :mod:`.distributed`: the processes, the locks, the cluster.
"""
