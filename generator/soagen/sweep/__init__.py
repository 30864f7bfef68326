"""Studies: one scenario run over many cases (``soagen sweep``, docs/sweeps.md).

A stage above the runtime: :mod:`soagen.sweep.study` reads a study file,
:mod:`soagen.sweep.cases` makes its cases (grid, random, Latin hypercube) with content
keys, :mod:`soagen.sweep.case_run` turns one case into a scenario, runs it and reduces it
to a row, :mod:`soagen.sweep.runner` runs the cases serially or on Dask, and
:mod:`soagen.sweep.results` writes the table, the summary and the plots. Workers use a
generated model folder alone (soagen.runtime), never the symbolic stages.
"""
