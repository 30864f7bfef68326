"""soagen: Spatial Operator Algebra equation generator for multibody dynamics.

The pipeline, one module a stage: :mod:`soagen.topology` (parse, validate) ->
:mod:`soagen.spatial`, :mod:`soagen.joints` (operators) -> :mod:`soagen.tree` (tree
dynamics) -> :mod:`soagen.build` (named CasADi Functions) -> :mod:`soagen.emit` (files)
-> :mod:`soagen.cli`. :mod:`soagen.numeric` is the independent numpy solution.
"""

__version__ = "0.1.0"
