"""Proven bounds on the best observation-based strategy of a :class:`~.pomdp.FinitePOMDP`,
and a controller that attains the lower one (:func:`belief_bounds`).

* **Upper.** The fast informed bound's alpha vectors (:meth:`FinitePOMDP.informed_values`)
  bound V at every belief, and their maxima at the corners; convexity makes the *sawtooth*
  interpolation over the corners and stored points ``(b_i, v_i)`` an upper bound,
  ``Vbar(b) = b.u + min(0, min_i phi_i (v_i - b_i.u))``, ``phi_i = min_{x: b_i(x) > 0}
  b(x) / b_i(x)`` (Hauskrecht 2000). The bound at b is the smaller of the two, and an upper
  backup at b (the Bellman step over the next round's bound) a new point.
* **Lower.** Alpha vectors of conditional plans: a row position now and, per next
  observation, a plan of the next round (or the seed strategy from there). A point-based
  backup at b makes the plan of the best position given the plans of the next round (per
  next observation the one best at tau), and its exact values on b's class. The seed is a
  strategy on observations improved by PSDP (:func:`~.pomdp.improved_positions`).
* **Search.** First a breadth sweep: beliefs met by sessions that act greedily on the
  upper bound (drawn with ``seed``, as many as the time left can back up), backed up from
  the last round to the first; then trials as in HSVI (Smith and Simmons 2004): from the
  initial belief, the position best for the upper bound, the observation whose weighted gap
  exceeds its share ``eps * gamma**-t`` the most, both bounds backed up on the way back; in
  turn. Stops when the gap at the initial belief is within the target, when no belief's gap
  exceeds its share, or at the time limit; the bounds hold whenever it stops.

Plans and points are kept per (round, group): the observations of a group have the same rows
(:attr:`FinitePOMDP.groups`), so their values are one function of the belief.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .pomdp import Controller, FinitePOMDP, improved_positions

ROUNDING = 1e-12     # relative: a gap this small is the bounds' rounding, not a gap
TRIALS_PER_SWEEP = 10
# Breadth sweeps are sized to fit in this share of the time left: a sweep cut short by the
# deadline loses its first rounds, which the initial belief's bounds rest on, and more
# sessions did better than more sweeps or trials (the bundled model with noisy perception,
# 10 s: 50 sessions a sweep, 19.1 % gap; 200, 18.4 %; 500, 17.5 %). The first draws at most
# FIRST_SESSIONS, for as long as backing up what they meet would take FIRST_RATIO times as
# long (measured there: 2.75); each later one doubles, keeps or halves the count of the
# one before, by its time times GROWTH (more points make each backup slower)
BREADTH = 0.8
FIRST_SESSIONS = 500
FIRST_RATIO = 4.0
GROWTH = 1.5
# no PSDP sweep of the seed starts after this share of the time limit: the search raises the
# lower bound past the seed, and the breadth sweeps gain more from the time (the bundled model
# with noisy perception: 7.89, then 20.07, 20.76 and 20.77 after PSDP sweeps of 1.2, 0.8 and
# 1.0 s)
SEEDING = 0.2
STALE = 32           # sessions in a row that meet no new belief: the sweep has met them all


@dataclass(frozen=True)
class BeliefBounds:
    """What :func:`belief_bounds` proved.

    Attributes
    ----------
    lower : float
        The value of ``controller`` from the initial state: a strategy attains it.
    upper : float
        No strategy acting on observations does better.
    mdp_upper : float
        The fully observed MDP's optimum (what the robot would score seeing the state).
    informed_upper : float
        The fast informed bound at the initial belief.
    seed : float
        The seed strategy's value after PSDP (where the lower bound started).
    target : float
        The gap asked for (absolute).
    converged : bool
        ``upper - lower <= target``.
    trials, backups : int
    seconds : float
    controller : Controller
    method : str
    """

    lower: float
    upper: float
    mdp_upper: float
    informed_upper: float
    seed: float
    target: float
    converged: bool
    trials: int
    backups: int
    seconds: float
    controller: Controller = field(repr=False)
    method: str = ("lower: alpha vectors of conditional plans (a breadth sweep, then HSVI "
                   "trials), seeded by PSDP; upper: sawtooth over the fast informed bound")

    @property
    def gap(self) -> float:
        return self.upper - self.lower


@dataclass(frozen=True, eq=False)
class _Dynamics:
    """One class's rows as dense arrays over its slots: ``reward[c, j]`` of the row at
    position j of member c, and ``move[c, i, j, c']`` the probability that it leads to member
    c' of the class of observation ``next_obs[i]``."""

    next_obs: np.ndarray
    reward: np.ndarray
    move: np.ndarray


def dynamics_of(pomdp: FinitePOMDP, y: int) -> _Dynamics:
    """:class:`_Dynamics` of observation y's class."""
    mdp, obs = pomdp.finite.kernel, pomdp.observation
    members, slot = pomdp.classes
    C = members.shape[1]
    valid = np.flatnonzero(members[y] >= 0)
    mem = members[y, valid]
    A = int(mdp.row_start[mem[0] + 1] - mdp.row_start[mem[0]])
    rows = (mdp.row_start[mem][:, None] + np.arange(A)).ravel()
    sub = mdp.select_rows(rows)
    lengths = np.diff(sub.indptr)
    from_c = np.repeat(np.repeat(valid, A), lengths)
    from_j = np.repeat(np.tile(np.arange(A), valid.size), lengths)
    next_obs, which = np.unique(obs[sub.indices], return_inverse=True)
    move = np.zeros((C, next_obs.size, A, C))
    np.add.at(move, (from_c, which, from_j, slot[sub.indices]), sub.data)
    reward = np.zeros((C, A))
    reward[valid] = mdp.reward[rows].reshape(valid.size, A)
    return _Dynamics(next_obs=next_obs, reward=reward, move=move)


class _Plans:
    """The lower bound: per (round, group) the alpha vectors of the plans made, their
    positions and successors (observation -> plan index at the next round's group; absent:
    the seed strategy), and the seed strategy's values per (round, observation)."""

    def __init__(self, pomdp: FinitePOMDP, seed_values: np.ndarray, seed_positions: np.ndarray):
        self.members, _ = pomdp.classes
        self.group = pomdp.groups
        self.seed_values = seed_values          # (T + 1, n)
        self.seed_positions = seed_positions    # (T, Z)
        self.alpha: dict[tuple[int, int], np.ndarray] = {}
        self.position: dict[tuple[int, int], list[int]] = {}
        self.successors: dict[tuple[int, int], list[dict[int, int]]] = {}

    def seed(self, t: int, ys: np.ndarray) -> np.ndarray:
        """The seed strategy's values on the classes of ``ys`` (shape (len(ys), C))."""
        mem = self.members[ys]
        return np.where(mem >= 0, self.seed_values[t, np.maximum(mem, 0)], 0.0)

    def best(self, t: int, ys: np.ndarray, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per next observation ``ys[i]`` and position j (``tau`` shape (Y, A, C)), the best
        plan at round t (-1: the seed) and its value at ``tau[i, j]``."""
        value = np.einsum("yjc,yc->yj", tau, self.seed(t, ys))
        best = np.full(value.shape, -1)
        groups = self.group[ys]
        for g in np.unique(groups):
            made = self.alpha.get((t, int(g)))
            if made is None:
                continue
            at = np.flatnonzero(groups == g)
            scores = tau[at] @ made.T                                   # (y, A, plans)
            pick = scores.argmax(axis=2)
            top = np.take_along_axis(scores, pick[..., None], axis=2)[..., 0]
            better = top > value[at]
            best[at] = np.where(better, pick, -1)
            value[at] = np.where(better, top, value[at])
        return best, value

    def alphas(self, t: int, ys: np.ndarray, plans: np.ndarray) -> np.ndarray:
        """The alpha vectors of ``plans[i]`` at round t, observation ``ys[i]``."""
        out = self.seed(t, ys)
        for i in np.flatnonzero(plans >= 0):
            out[i] = self.alpha[(t, int(self.group[ys[i]]))][plans[i]]
        return out

    def add(self, t: int, y: int, alpha: np.ndarray, position: int,
            successors: dict[int, int]) -> None:
        key = (t, int(self.group[y]))
        if key in self.alpha:
            self.alpha[key] = np.vstack([self.alpha[key], alpha])
        else:
            self.alpha[key], self.position[key], self.successors[key] = alpha[None], [], []
        self.position[key].append(position)
        self.successors[key].append(successors)


def informed_bound(informed: np.ndarray, members: np.ndarray, t: int, ys: np.ndarray,
                   tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The fast informed bound at round t: at each ``tau[i, j]`` (shape (Y, A, C),
    unnormalised) of observation ``ys[i]``, ``max_p tau[i, j] . alpha_t(., p)`` over the
    positions p its class has (shape (Y, A)), and its value at each corner of those classes
    (shape (Y, C); 0 past a class's size). ``informed`` is
    :meth:`FinitePOMDP.informed_values`, ``members`` :attr:`FinitePOMDP.classes`' first."""
    mem = members[ys]
    alpha = informed[t, np.maximum(mem, 0)]                             # (Y, C, positions)
    alpha = np.where((mem >= 0)[..., None], alpha, 0.0)
    has = np.asarray(np.isfinite(alpha).all(axis=1))                   # (Y, positions)
    alpha = np.where(has[:, None, :], alpha, 0.0)
    bound = np.where(has[:, None, :], np.einsum("yjc,ycp->yjp", tau, alpha), -np.inf).max(axis=2)
    corner = np.where(has[:, None, :], alpha, -np.inf).max(axis=2)
    return bound, np.where(mem >= 0, corner, 0.0)


class _Points:
    """The upper bound: per (round, group) the stored beliefs and their values, over the fast
    informed bound's alpha vectors and corners."""

    def __init__(self, pomdp: FinitePOMDP, informed: np.ndarray):
        self.members, _ = pomdp.classes
        self.group = pomdp.groups
        self.informed = informed                 # (T + 1, n, positions)
        self.beliefs: dict[tuple[int, int], np.ndarray] = {}
        self.values: dict[tuple[int, int], np.ndarray] = {}

    def value(self, t: int, ys: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """The bound at each ``tau[i, j]`` (shape (Y, A, C), unnormalised) of observation
        ``ys[i]``: shape (Y, A)."""
        bound, corner = informed_bound(self.informed, self.members, t, ys, tau)
        base = np.einsum("yjc,yc->yj", tau, corner)
        groups = self.group[ys]
        for g in np.unique(groups):
            key = (t, int(g))
            if key not in self.beliefs:
                continue
            at = np.flatnonzero(groups == g)
            points, values = self.beliefs[key], self.values[key]
            excess = values[None, :] - corner[at] @ points.T                # (y, P) <= 0
            with np.errstate(divide="ignore", invalid="ignore"):
                ratio = np.where(points[None, None] > 0,
                                 tau[at][:, :, None, :] / points[None, None], np.inf)
            phi = ratio.min(axis=3)                                     # (y, A, P)
            saw = base[at] + np.minimum(0.0, (phi * excess[:, None, :]).min(axis=2))
            bound[at] = np.minimum(bound[at], saw)
        return bound

    def add(self, t: int, y: int, belief: np.ndarray, value: float) -> None:
        key = (t, int(self.group[y]))
        if key in self.beliefs:
            self.beliefs[key] = np.vstack([self.beliefs[key], belief])
            self.values[key] = np.append(self.values[key], value)
        else:
            self.beliefs[key], self.values[key] = belief[None].copy(), np.array([value])


@dataclass
class _Look:
    """One belief's look-ahead: per position, both bounds' Q; per next observation the
    unnormalised next beliefs, both bounds there and the lower bound's best plan."""

    lower_q: np.ndarray          # (A,)
    upper_q: np.ndarray          # (A,)
    next_obs: np.ndarray         # (Y,)
    tau: np.ndarray              # (Y, A, C)
    upper_next: np.ndarray       # (Y, A)
    lower_next: np.ndarray       # (Y, A)
    best_plan: np.ndarray        # (Y, A)


class _Search:
    def __init__(self, pomdp: FinitePOMDP, informed: np.ndarray, seed_values: np.ndarray,
                 seed_positions: np.ndarray):
        self.pomdp = pomdp
        self.gamma = pomdp.finite.kernel.gamma
        self.horizon = pomdp.finite.horizon
        self.plans = _Plans(pomdp, seed_values, seed_positions)
        self.points = _Points(pomdp, informed)
        self.group = pomdp.groups
        self.dynamics: dict[int, _Dynamics] = {}
        self.backups = 0

    def dynamics_at(self, y: int) -> _Dynamics:
        g = int(self.group[y])
        if g not in self.dynamics:          # one class stands for its group: the same rows
            self.dynamics[g] = dynamics_of(self.pomdp, y)
        return self.dynamics[g]

    def look(self, t: int, y: int, b: np.ndarray) -> _Look:
        dyn = self.dynamics_at(y)
        tau = np.einsum("c,cyjd->yjd", b, dyn.move)
        now = b @ dyn.reward
        upper_next = self.points.value(t + 1, dyn.next_obs, tau)
        best, lower_next = self.plans.best(t + 1, dyn.next_obs, tau)
        return _Look(lower_q=now + self.gamma * lower_next.sum(axis=0),
                     upper_q=now + self.gamma * upper_next.sum(axis=0), next_obs=dyn.next_obs,
                     tau=tau, upper_next=upper_next, lower_next=lower_next, best_plan=best)

    def bounds_at(self, t: int, y: int, b: np.ndarray) -> tuple[float, float]:
        ys, tau = np.array([y]), b[None, None, :]
        _, lower = self.plans.best(t, ys, tau)
        upper = self.points.value(t, ys, tau)
        return float(lower[0, 0]), float(upper[0, 0])

    def backup(self, t: int, y: int, b: np.ndarray) -> _Look:
        """Add the lower bound's plan and the upper bound's point at b."""
        look = self.look(t, y, b)
        self.backups += 1
        j = int(look.lower_q.argmax())
        plans = look.best_plan[:, j]
        successors = {int(y2): int(p) for y2, p in zip(look.next_obs, plans, strict=True)
                      if p >= 0}
        dyn = self.dynamics_at(y)
        future = self.plans.alphas(t + 1, dyn.next_obs, plans)               # (Y, C)
        alpha = dyn.reward[:, j] + self.gamma * np.einsum("cyd,yd->c", dyn.move[:, :, j],
                                                          future)
        self.plans.add(t, y, alpha, j, successors)
        self.points.add(t, y, b, float(look.upper_q.max()))
        return look

    def sweep(self, b0: np.ndarray, y0: int, sessions: int, rng: np.random.Generator,
              meet_until: float, deadline: float, eps: float) -> tuple[int, float]:
        """Back up, last round first, the beliefs that sessions acting greedily on the upper
        bound meet, where the gap exceeds its share ``eps * gamma**-t``: at most ``sessions``
        of them, drawn until ``meet_until`` (a ``time.perf_counter()``), or until
        :data:`STALE` sessions in a row meet no belief not met before. Returns how many
        sessions it drew and the seconds it took (inf if the deadline cut it short)."""
        began = time.perf_counter()
        met: list[dict[bytes, tuple[int, np.ndarray]]] = [{} for _ in range(self.horizon)]
        stale, drawn = 0, 0
        while drawn < sessions:
            drawn += 1
            t, y, b = 0, y0, b0
            new = False
            while t < self.horizon:
                key = np.round(b, 12).tobytes() + y.to_bytes(8, "little")
                if key not in met[t]:
                    met[t][key], new = (y, b), True
                dyn = self.dynamics_at(y)
                tau = np.einsum("c,cyjd->yjd", b, dyn.move)
                upper = b @ dyn.reward + self.gamma * self.points.value(
                    t + 1, dyn.next_obs, tau).sum(axis=0)
                j = int(upper.argmax())
                mass = tau[:, j].sum(axis=1)
                i = int(rng.choice(mass.size, p=mass / mass.sum()))
                t, y, b = t + 1, int(dyn.next_obs[i]), tau[i, j] / mass[i]
            stale = 0 if new else stale + 1
            if time.perf_counter() > meet_until or stale >= STALE:
                break
        for t in range(self.horizon - 1, -1, -1):
            for y, b in met[t].values():
                if time.perf_counter() > deadline:
                    return drawn, float("inf")
                lower, upper = self.bounds_at(t, y, b)
                if upper - lower > eps * self.gamma ** -t:
                    self.backup(t, y, b)
        return drawn, time.perf_counter() - began

    def trial(self, b0: np.ndarray, y0: int, eps: float) -> None:
        path: list[tuple[int, int, np.ndarray]] = []
        t, y, b = 0, y0, b0
        while t < self.horizon:
            lower, upper = self.bounds_at(t, y, b)
            if upper - lower <= eps * self.gamma ** -t:
                break
            look = self.look(t, y, b)
            path.append((t, y, b))
            j = int(look.upper_q.argmax())
            mass = look.tau[:, j].sum(axis=1)
            excess = (look.upper_next[:, j] - look.lower_next[:, j]
                      - eps * self.gamma ** -(t + 1) * mass)
            i = int(excess.argmax())
            if excess[i] <= 0 or mass[i] <= 0:
                break
            t, y, b = t + 1, int(look.next_obs[i]), look.tau[i, j] / mass[i]
        for t, y, b in reversed(path):
            self.backup(t, y, b)

    def controller(self, y0: int, b0: np.ndarray) -> Controller:
        """The plans as a controller: a node per plan made (shared by the observations of
        its group), and the seed strategy's node of every (round, observation)."""
        plans, group = self.plans, self.group
        T, n_obs = self.horizon, self.pomdp.n_observations
        made = sorted(key for key in plans.alpha if key[0] < T)
        counts = np.array([len(plans.position[key]) for key in made], dtype=np.int64)
        first = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        at = {key: int(f) for key, f in zip(made, first[:-1], strict=True)}
        seed_node = int(first[-1]) + np.arange(T * n_obs, dtype=np.int64).reshape(T, n_obs)
        seed_t, seed_y = np.divmod(np.arange(T * n_obs), n_obs)
        rounds = np.concatenate([np.repeat([t for t, _ in made], counts), seed_t])
        node_group = np.concatenate([np.repeat([g for _, g in made], counts), group[seed_y]])
        position = np.concatenate([np.array([p for key in made for p in plans.position[key]],
                                            dtype=np.int64),
                                   plans.seed_positions[seed_t, seed_y]])
        edges = [((at[key] + i) * n_obs + y2, at[(key[0] + 1, int(group[y2]))] + plan)
                 for key in made for i, successors in enumerate(plans.successors[key])
                 for y2, plan in successors.items()]
        edge = np.array(sorted(edges), dtype=np.int64).reshape(-1, 2)
        best, value = plans.best(0, np.array([y0]), b0[None, None, :])
        start = int(seed_node[0, y0]) if best[0, 0] < 0 else \
            at[(0, int(group[y0]))] + int(best[0, 0])
        return Controller(round=rounds.astype(np.int64), group=node_group.astype(np.int64),
                          position=position.astype(np.int64), start=start,
                          edge_key=edge[:, 0], edge_node=edge[:, 1], seed_node=seed_node,
                          n_obs=n_obs, value=float(value[0, 0]), plans=int(first[-1]))


def belief_bounds(pomdp: FinitePOMDP, seed_positions: np.ndarray, gap: float = 0.01,
                  time_limit: float = 10.0, relative: bool = True, sessions: int = 4096,
                  seed: int = 0,
                  progress: Callable[[float, float], None] | None = None) -> BeliefBounds:
    """Bounds on the best observation-based strategy's value from the initial state (see the
    module docstring), and a controller that attains the lower one.

    Parameters
    ----------
    pomdp : FinitePOMDP
    seed_positions : ndarray of int, shape (horizon, n_obs)
        A strategy on observations (a row position per round and observation); PSDP improves
        it and the lower bound starts from the better.
    gap : float
        Stop when ``upper - lower <= gap`` (times ``|upper|`` when ``relative``).
    time_limit : float
        Seconds; the bounds hold whenever the search stops.
    sessions : int
        At most this many sessions' beliefs a breadth sweep backs up (each is sized to the
        time left: :data:`BREADTH`).
    seed : int
        Their random stream (the same seed gives the same bounds, given the same time).
    progress : callable, optional
        Called with (lower, upper) after each stage and trial.
    """
    finite = pomdp.finite
    began = time.perf_counter()
    deadline = began + time_limit
    mdp_values = pomdp.corner_values()
    informed = pomdp.informed_values()
    seed_positions, _ = improved_positions(pomdp, seed_positions,
                                           deadline=began + SEEDING * time_limit)
    seed_values = pomdp.values(seed_positions)
    search = _Search(pomdp, informed, seed_values, seed_positions)
    members, slot = pomdp.classes
    x0 = finite.kernel.initial
    y0 = int(pomdp.observation[x0])
    b0 = np.zeros(members.shape[1])
    b0[slot[x0]] = 1.0
    start_lower, informed_upper = search.bounds_at(0, y0, b0)

    def target_of(upper: float) -> float:
        # a gap of rounding only is closed: the bounds' sums differ in order
        return max(gap * abs(upper) if relative else gap, ROUNDING * max(1.0, abs(upper)))

    if progress is not None:
        progress(start_lower, informed_upper)
    rng = np.random.default_rng(seed)
    width, first = min(FIRST_SESSIONS, sessions), True
    trials = 0
    lower, upper = start_lower, informed_upper
    while upper - lower > target_of(upper) and time.perf_counter() < deadline:
        # breadth (the beliefs sessions meet) then depth (where the gap is), in turn
        now = time.perf_counter()
        meet_until = now + BREADTH * (deadline - now) / (1 + FIRST_RATIO) if first else deadline
        drawn, took = search.sweep(b0, y0, width, rng, meet_until, deadline, target_of(upper))
        first = False
        done = search.backups
        for _ in range(TRIALS_PER_SWEEP):
            lower, upper = search.bounds_at(0, y0, b0)
            if upper - lower <= target_of(upper) or time.perf_counter() > deadline:
                break
            search.trial(b0, y0, target_of(upper))
            trials += 1
        lower, upper = search.bounds_at(0, y0, b0)
        if progress is not None:
            progress(lower, upper)
        if search.backups == done and trials:   # no belief left whose gap exceeds its share
            break
        room = BREADTH * (deadline - time.perf_counter())
        width = min(sessions, 2 * drawn) if 2 * GROWTH * took <= room else \
            drawn if GROWTH * took <= room else max(1, drawn // 2)
    target = target_of(upper)
    controller = search.controller(y0, b0)
    return BeliefBounds(lower=controller.value, upper=upper, mdp_upper=float(mdp_values[0, x0]),
                        informed_upper=informed_upper, seed=float(seed_values[0, x0]),
                        target=target, converged=upper - controller.value <= target,
                        trials=trials, backups=search.backups,
                        seconds=time.perf_counter() - began, controller=controller)
