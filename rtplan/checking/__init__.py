"""Model checking a PwD model with the engine's checker (:mod:`rtplan.mdp.props`):

* :mod:`.queries`: a list of properties as one job (parsed, validated, checked; each fault
  placed in the file it came from), what ``rtplan check`` runs;
* :mod:`.kernel`: properties of the episodic form checked on its round kernel, without
  unrolling;
* :mod:`.safety`, :mod:`.pareto`, :mod:`.multi`: the best strategy under a bound, the exact
  front, and Storm's multi-objective queries;
* :mod:`.prism`, :mod:`.dot`: a PRISM program of the episodic form, the picture of a chain.
"""
