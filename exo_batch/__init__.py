"""``exo batch``: many trials through ``exo process`` on a Dask cluster, with a dataset table.

A manifest (:mod:`exo_batch.manifest`) lists trials; each runs as one Dask task
(:mod:`exo_batch.trial_job`), writes its outputs atomically and returns per-leg rows and
gait-normalised curves (:mod:`exo_batch.metrics`); :mod:`exo_batch.runner` skips trials
whose outputs are up to date and isolates failures; :mod:`exo_batch.table` writes the
cohort table (Parquet and CSV) and the mean +/- SD curves per condition.
"""
