"""Q-learning on the compiled model: the paper's revised Q-learning and two baselines.

:mod:`rtplan.ql.arrays` derives, in one place, the plain arrays the compiled loops
(:mod:`rtplan.ql.loops`, numba) sample from, under the contract of :mod:`rtplan.ql.contract`;
:mod:`rtplan.ql.protocol` runs the paper's training and evaluation protocol and returns its
measurements; :class:`rtplan.ql.learner.QLearner` offers the same pieces one call at a time,
for other protocols.
"""
