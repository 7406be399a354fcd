"""The semantics of a PwD model: what a session is, written once.

* :mod:`.forms`: the model compiled into its episodic and stationary forms (the layout of the
  augmented states (s, k, m) and the rules of a round);
* :mod:`.batch`: many models of one shape solved at once by one compiled sweep each;
* :mod:`.evaluate`: exact evaluation of a strategy, and P_min / P_max of stopping;
* :mod:`.exact`: the exact answer ``rtplan solve --exact`` reports;
* :mod:`.exported`: a form as an explicit model with its reward structures (for exports and
  checkers);
* :mod:`.simulate`: Monte Carlo sessions from the compiled kernel's rows.
"""
