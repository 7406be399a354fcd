"""Studies: a grid (or a design's draws) of points, each solved, checked, learned or analysed,
on this machine's processes or a Dask cluster, resumable and losing nothing.

:func:`rtplan.sweep.run.run_study` is what ``rtplan sweep`` runs: :mod:`.study_file` reads the
file, :mod:`.params` makes each point's model, :mod:`.analyses` computes a task's rows,
:mod:`.executors` runs the tasks, :mod:`.store` keeps the parts and the results, and
:mod:`.summary` writes ``summary.md`` and its figures.
"""
