"""Model checking a PwD model with the engine's checker (:mod:`rtplan.mdp.props`):

* :mod:`.kernel`: properties of the episodic form checked on its round kernel, without
  unrolling (what ``rtplan check`` uses);
* :mod:`.safety`, :mod:`.pareto`, :mod:`.multi`: the best strategy under a bound, the exact
  front, and Storm's multi-objective queries;
* :mod:`.prism`, :mod:`.dot`: a PRISM program of the episodic form, the picture of a chain.
"""
