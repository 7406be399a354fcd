"""How the exact answers depend on the uncertain transition probabilities.

:mod:`.gradient` derivatives by the adjoint (occupancy) formula; :mod:`.switching` switching
points by exact re-solves; :mod:`.sampling` models drawn from Dirichlet rows, solved in a
batch; :mod:`.robust` robust dynamic programming over L1 balls; :mod:`.analysis` puts the
sections together, and :mod:`.render` writes them as a report.
"""
