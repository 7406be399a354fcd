"""How the exact answers depend on the uncertain transition probabilities.

:mod:`.gradient` derivatives by the adjoint (occupancy) formula; :mod:`.robust` robust dynamic
programming over L1 balls around the rows.
"""
