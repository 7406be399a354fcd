"""Model checking a PwD model with the engine's checker (:mod:`rtplan.mdp.props`):

* :mod:`.explicit`: the model as an explicit model (the episodic form unrolled, or the
  stationary form) with its reward structures, for exports and outside checkers;
* :mod:`.kernel`: properties of the episodic form checked on its round kernel, without
  unrolling (what ``rtplan check`` uses);
* :mod:`.strategies`, :mod:`.strategy_file`: the strategies a user names, and as files;
* :mod:`.constrain`, :mod:`.pareto`: the best strategy under a bound, and the exact front;
* :mod:`.prism`, :mod:`.dot`: a PRISM program of the episodic form, the picture of a chain.
"""
