"""Benchmark: the paper's Q-learning protocol in rtplan's compiled kernel against the way
people usually write it (a Gymnasium-style ``env.step`` loop in Python), in one run.

The step-loop version samples from the same compiled model (per-row cumulative tables,
``numpy`` generator, ``searchsorted``) and runs the same revised update, so both do the same
work. It is timed on a slice of the protocol (``--python-epochs``) and compared per session
step; rtplan runs the whole protocol: 1500 epochs x (30 training + 40 greedy + 30 random)
sessions, the top-5 runs and the 20 recorded sessions.

    python analyses/bench/ql.py [--seeds 32] [--python-epochs 10]
"""

from __future__ import annotations

import argparse
import time

import numpy as np


class RTEnv:
    """A Gymnasium-style environment over the compiled kernel: ``reset() -> (obs, info)``,
    ``step(a) -> (obs, reward, terminated, truncated, info)``; obs is the PwD state, and the
    forced choice happens inside ``step`` as a step of its own with action None."""

    def __init__(self, aug, seed):
        from rtplan.ql.arrays import sim_arrays
        self.sim = sim_arrays(aug)
        mdp = aug.mdp
        self.cum = np.cumsum(mdp.data)
        self.before = np.concatenate([[0.0], self.cum])[mdp.indptr[:-1]]
        self.mdp = mdp
        self.rng = np.random.default_rng(seed)

    def reset(self):
        self.x, self.t = self.sim.initial, 0
        return self.sim.env.pwd[self.x], {"forced": self.sim.env.forced_row[self.x] >= 0}

    def step(self, action):
        sim = self.sim
        row = sim.env.forced_row[self.x] if action is None else sim.env.action_rows[self.x, action]
        hi = self.mdp.indptr[row + 1]
        u = self.before[row] + self.rng.random() * (self.cum[hi - 1] - self.before[row])
        j = min(int(np.searchsorted(self.cum, u, side="right")), hi - 1)
        self.x, self.t = int(sim.env.indices[j]), self.t + 1
        terminated = sim.env.kind[self.x] != 0
        truncated = not terminated and self.t >= sim.horizon
        return (sim.env.pwd[self.x], float(sim.env.reward[j]), terminated, truncated,
                {"forced": sim.env.forced_row[self.x] >= 0})


def python_protocol(aug, epochs, seed):
    """Revised QL with the paper's protocol, written as a plain step loop. Returns the number of
    session steps taken."""
    env = RTEnv(aug, seed)
    rng = np.random.default_rng(seed + 1)
    S, A, gamma = env.sim.n_pwd, env.sim.n_actions, env.sim.gamma
    Q = np.zeros((S, A))
    steps = 0

    def session(policy=None, learn=False, random=False):
        nonlocal steps
        s, info = env.reset()
        prev = None
        done, G = False, 0.0
        while not done:
            if info["forced"]:
                s2, r, term, trunc, info = env.step(None)
                if learn and prev is not None:
                    target = r + (0.0 if term else gamma * Q[s2].max())
                    Q[prev] += 0.05 * (target - Q[prev])
            else:
                if random or (learn and rng.random() < 0.1):
                    a = int(rng.integers(A))
                else:
                    a = int(np.argmax(Q[s])) if policy is None else policy[s]
                s2, r, term, trunc, info = env.step(a)
                if learn:
                    target = r + (0.0 if term else gamma * Q[s2].max())
                    Q[s, a] += 0.05 * (target - Q[s, a])
                prev = (s, a)
            G += r
            steps += 1
            s, done = s2, term or trunc
        return G

    for _ in range(epochs):
        for i in range(30):
            session(learn=True)
            if i == 9:
                greedy = Q.argmax(axis=1)
                for _ in range(40):
                    session(policy=greedy)
        for _ in range(30):
            session(random=True)
    return steps


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=32)
    parser.add_argument("--python-epochs", type=int, default=10)
    args = parser.parse_args(argv)
    from rtplan import compile_model, load_model
    from rtplan.ql.arrays import sim_arrays
    from rtplan.ql.learner import QLearner
    from rtplan.ql.protocol import ProtocolSettings, run_protocol, run_seeds
    aug = compile_model(load_model("yuan2021"), "R1")

    start = time.perf_counter()
    run_protocol(aug, "revised", 0, ProtocolSettings(epochs=2, last_n=60))
    warm = time.perf_counter() - start
    def best_of_3(threads):
        times = []
        for seed in range(3):
            start = time.perf_counter()
            run_protocol(aug, "revised", seed, threads=threads)
            times.append(time.perf_counter() - start)
        return min(times)
    one = best_of_3(2)          # evaluations beside the training, on the second core
    one_thread = best_of_3(1)
    # where one seed's time goes: the 45,000 training sessions alone, then 100,000 sessions of
    # its pi*' (the evaluations' kind of loop)
    sim = sim_arrays(aug)
    best = run_protocol(aug, "revised", 0, sim=sim).best.policy
    learner = QLearner(aug, "revised", 0, sim=sim)
    start = time.perf_counter()
    learner.train(45_000)
    training = time.perf_counter() - start
    start = time.perf_counter()
    learner.play(best, 100_000)
    fixed = time.perf_counter() - start

    start = time.perf_counter()
    run_seeds(aug, "revised", list(range(args.seeds)), threads=2)
    many = time.perf_counter() - start

    start = time.perf_counter()
    py_steps = python_protocol(aug, args.python_epochs, 0)
    py_time = time.perf_counter() - start
    per_step_py = py_time / py_steps
    # the same protocol in the step loop: scale its measured cost per step to the full run
    full_py = per_step_py * py_steps * (1500 / args.python_epochs)

    print(f"first call in this process (kernel from the on-disk cache, or compiled): {warm:.2f} s")
    print(f"rtplan, whole paper protocol, one seed (best of 3), 2 threads: {one:.3f} s   "
          f"(target 0.25 s)")
    print(f"  on one thread (evaluations after each piece of training):  {one_thread:.3f} s")
    print(f"  45,000 training sessions alone: {training:.3f} s; 100,000 sessions of "
          f"pi*': {fixed:.3f} s")
    print(f"rtplan, {args.seeds} seeds in 2 threads:                       {many:.2f} s   "
          f"(target 5 s)")
    print(f"Gymnasium-style step loop, {args.python_epochs} epochs: {py_time:.2f} s for "
          f"{py_steps} steps ({per_step_py * 1e6:.2f} us/step); whole protocol ~{full_py:.0f} s")
    print(f"ratio (step loop / rtplan, whole protocol): {full_py / one:.0f}x with 2 threads, "
          f"{full_py / one_thread:.0f}x on one   (target 200x)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
