"""A Gymnasium environment on a compiled PwD model (extra ``[gym]``: gymnasium >= 1.0).

``ReminiscenceEnv`` samples the same arrays as every other part of rtplan: the rows of the
episodic model's kernel (:class:`rtplan.pwd.forms.EpisodicModel`), one row per robot action;
nothing here re-implements the dynamics. Importing this module registers it as
``rtplan/Reminiscence-v0``, so ``gymnasium.make("rtplan.gym:rtplan/Reminiscence-v0")`` works
without importing it first.

Spaces
------
action_space
    ``Discrete(n_actions)``: the model's learnable actions in its order (``easy, moderate,
    difficult, repeat, explain, comfort`` for the bundled model); their names are in
    ``info["action_names"]`` after :meth:`reset`. Where the robot chooses the trigger kind it
    offers with the choice (``[kinds] next = "robot"``) or the first trigger's kind (``first =
    "robot"``), ``MultiDiscrete([n_actions, kinds])``: the prompt, and the kind offered should
    the choice fall due after it (names in ``info["offers"]``), or, in a session's first
    step where the robot chooses the first kind, the kind it opens with.
observation_space
    ``Discrete(S)``: the PwD state's index in the model's order (S = 18 for the bundled model;
    names in ``info["state_names"]``); with ``observe_factors=True``,
    ``MultiDiscrete([levels of each factor])``: the level of each of the model's factors
    (names in ``info["factors"]``). With ``observe_counter=True`` two more entries follow,
    k = the run of bad moments so far and trigger - 1: ``MultiDiscrete([S, K, M])`` or
    ``MultiDiscrete([levels..., K, M])``. A finished session shows the last state it was in
    (``stopped`` and ``ended`` are no PwD states). Where the robot chooses the first kind, a
    session starts before any kind is chosen: that observation is ``S`` (``Discrete(S + 1)``),
    or, by factors, the initial state's levels with the trigger's level ``kinds`` (one level
    more than it has). Where the first kind is drawn, :meth:`reset` draws it, and the first
    observation shows it.

Dynamics
--------
A step is the agent's action: the kernel row of (state, k, trigger) for that action is sampled.
When the choice falls due (``choice_after`` bad moments in a row) it happens inside the same
:meth:`step`, as the model's next round, and again while it stays due (with ``choice_after = 1``
a ``continue`` makes it due at once): the last outcome (``stop``, ``continue``, ``change``) and
its reward are in ``info["choice"]``, and the step's reward is the sum of the rounds' rewards.
``terminated``: the PwD stopped, or the triggers ran out; ``truncated``: the round limit
(``max_rounds``, the choice's rounds counted) was reached. ``info["rounds"]`` counts the
rounds, ``info["discount"]`` is ``gamma ** rounds`` before the step, so that a discounted
return the way the exact solver counts it is ``sum(info["discount"] * reward)`` (exact when no
choice happens inside a step; within one round otherwise).

``render_mode="ansi"``: :meth:`render` returns the state in words.
"""

from __future__ import annotations

from typing import Any

import numpy as np

try:
    import gymnasium
    from gymnasium import spaces
except ModuleNotFoundError as exc:           # pragma: no cover - depends on the install
    raise ModuleNotFoundError("rtplan.gym needs gymnasium: pip install 'rtplan[gym]'",
                              name=exc.name) from None

from .model import PwdModel, load_model
from .pwd.forms import compile_episodic

ENV_ID = "rtplan/Reminiscence-v0"
_RELEVANCE = ("gives no response", "answers irrelevantly", "answers relevantly")
_EMOTION = ("is negative", "is neutral", "is positive")


class ReminiscenceEnv(gymnasium.Env):
    """A session of reminiscence therapy with a simulated PwD (see the module docstring).

    Parameters
    ----------
    model : str or PwdModel
        A bundled model's name, a model file, or a loaded model.
    reward : str, optional
        The reward set (default: the model's).
    observe_counter : bool
        Observe (PwD state, k, trigger - 1) instead of the PwD state alone.
    observe_factors : bool
        Observe the PwD state as the level of each factor instead of its index.
    render_mode : {"ansi"}, optional
    """

    metadata = {"render_modes": ["ansi"], "render_fps": 4}

    def __init__(self, model: str | PwdModel = "yuan2021", reward: str | None = None,
                 observe_counter: bool = False, render_mode: str | None = None,
                 observe_factors: bool = False):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode {render_mode!r}: one of "
                             f"{self.metadata['render_modes']} or None")
        self.model = load_model(model) if isinstance(model, str) else model
        self.aug = compile_episodic(self.model, reward)
        self.observe_counter, self.render_mode = observe_counter, render_mode
        self.observe_factors = observe_factors
        mdp = self.aug.mdp
        S, A = self.model.n_states, self.model.n_actions
        K, M = self.aug.choice_after, self.model.episode.max_triggers
        # where the robot chooses the trigger kind it offers with the choice, an action is
        # (prompt, the kind offered should the choice fall due after it)
        self._offers = len(self.model.offers)
        opening = self.aug.opening
        self._opening = opening.state if opening is not None and not opening.drawn else -1
        kinds = self.model.kinds.n_kinds if self.model.kinds is not None else 1
        choices = max(self._offers, kinds if self._opening >= 0 else 1)
        self.action_space = spaces.Discrete(A) if choices == 1 else \
            spaces.MultiDiscrete([A, choices])
        opens = 1 if self._opening >= 0 else 0     # the observation before the first kind
        state = [len(f.levels) for f in self.model.space.factors] if observe_factors else [S]
        state[-1] += opens
        counter = [K, M] if observe_counter else []
        self.observation_space = (spaces.Discrete(S) if state == [S] and not counter
                                  else spaces.MultiDiscrete([*state, *counter]))
        self._row = self.aug.action_rows
        self._sampler = self.aug.sampler
        self._run: int | None = None   # the seed of the run of sessions, and the session
        self._session, self._stream = 0, 0
        self._x, self._t = mdp.initial, 0
        self._seen = self._x          # the last live state: what a finished session shows

    # -- the contract -------------------------------------------------------------------
    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        """Start a session at the model's initial state (trigger 1, no bad moment): session 0
        of the run with ``seed``, or the run's next session (a run of a seed drawn from
        ``np_random`` if none was ever given). A run's sessions are those ``rtplan
        simulate`` draws with its seed (the engine's one sampler)."""
        from .mdp.sampleloops import draw_one, session_state
        super().reset(seed=seed)
        if seed is not None or self._run is None:
            self._run = seed if seed is not None else int(self.np_random.integers(2**63))
            self._session = 0
        else:
            self._session += 1
        self._stream = int(session_state(np.uint64(self._run), self._session))
        self._x, self._t = self.aug.mdp.initial, 0
        opening = self.aug.opening
        if opening is not None and opening.drawn:      # the first kind, drawn as the sampler
            stand = self.aug.stand_ins                  # draws it: before the first entry
            j, self._stream = draw_one(stand.indptr, stand.keep, stand.alias, 0,
                                       np.uint64(self._stream))
            self._x, self._stream = int(opening.starts[j]), int(self._stream)
        self._seen = self._x
        return self._observation(), {
            "action_names": list(self.model.actions), "offers": list(self.model.offers),
            "state_names": self.model.state_names,
            "factors": {f.name: list(f.levels) for f in self.model.space.factors}, "rounds": 0}

    def step(self, action) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        """One robot action, and the forced choice after it when it falls due."""
        if not self.action_space.contains(action):
            raise ValueError(f"action {action!r} is not in {self.action_space}")
        offer = 0
        if not isinstance(self.action_space, spaces.Discrete):
            action, offer = int(action[0]), int(action[1])
        if self.aug.terminal[self._x] or self._t >= self.aug.horizon:
            raise RuntimeError("the session is over: call reset()")
        info: dict[str, Any] = {"discount": self.aug.mdp.gamma ** self._t}
        if self._x == self._opening:                # open with the kind chosen
            assert self.aug.opening is not None
            self._x = int(self.aug.opening.starts[offer])
        elif self._offers == 1:       # the kind component chooses only the first kind
            offer = 0
        row = int(self._row[self._x, int(action)])
        if row < 0:
            raise ValueError(f"action {self.model.actions[int(action)]!r} is not offered in "
                             f"{self.aug.mdp.state_names[self._x]}")
        reward = self._round(row)
        while self._forced() and self._t < self.aug.horizon:   # again after continue if K = 1
            before = self._x
            got = self._round(int(self._row[self._x, self.model.n_actions]) + offer)
            reward += got
            info["choice"] = {"outcome": self._outcome(before, self._x), "reward": got}
        info["rounds"] = self._t
        terminated = bool(self.aug.terminal[self._x])
        truncated = not terminated and self._t >= self.aug.horizon
        return self._observation(), float(reward), terminated, truncated, info

    def render(self) -> str | None:
        """The state in words (``render_mode="ansi"``)."""
        if self.render_mode != "ansi":
            return None
        aug, x = self.aug, self._x
        if aug.terminal[x]:
            return f"round {self._t}: the session is over ({aug.mdp.state_names[x]})"
        if x == self._opening:
            return "round 0: the session opens; the robot chooses the first trigger's kind"
        st = self.model.states[aug.pwd[x]]
        return (f"round {self._t}, trigger {aug.m[x]}: {self._in_words(st)} "
                f"({st.name}; bad moments in a row: {aug.k[x]})")

    def _in_words(self, st) -> str:
        if self.model.space.is_paper:
            rel, emo, conf = st.levels
            return (f"the PwD {_RELEVANCE[rel]}, {_EMOTION[emo]} and is "
                    f"{'confused' if conf else 'not confused'}")
        return "the PwD is " + ", ".join(f"{f.name} {f.levels[i]}" for f, i in
                                         zip(self.model.space.factors, st.levels, strict=True))

    # -- sampling the kernel -------------------------------------------------------------
    def _round(self, row: int) -> float:
        """Sample ``row``'s entry from the session's stream: move there, one round on, its
        reward."""
        mdp = self.aug.mdp
        j, self._stream = self._sampler.draw(row, self._stream)
        self._x, self._t = int(mdp.indices[j]), self._t + 1
        if not self.aug.terminal[self._x]:
            self._seen = self._x
        return float(mdp.entry_reward[j])

    def _forced(self) -> bool:
        return not self.aug.terminal[self._x] and self.aug.k[self._x] == self.aug.choice_after

    def _outcome(self, before: int, after: int) -> str:
        aug = self.aug
        if after == aug.stopped:
            return "stop"
        if after == aug.ended or aug.m[after] > aug.m[before]:
            return "change"
        return "continue"

    def _observation(self):
        """The observation of the current state; once the session is over, that of the last
        state it was in (the PwD's last state, with its run and trigger)."""
        aug, x = self.aug, self._seen
        state = list(self.model.states[aug.pwd[x]].levels) if self.observe_factors \
            else [int(aug.pwd[x])]
        if x == self._opening:        # no kind yet: the trigger's (last) level one past its own
            assert self.model.kinds is not None
            state[-1] = self.model.kinds.n_kinds if self.observe_factors else \
                self.model.n_states
        if not self.observe_counter and not self.observe_factors:
            return state[0]
        counter = [min(int(aug.k[x]), aug.choice_after - 1), aug.m[x] - 1] \
            if self.observe_counter else []
        return np.array([*state, *counter], dtype=np.int64)


if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="rtplan.gym:ReminiscenceEnv")
