"""Synthetic-user episodes on the point-robot task: the vectorised runner against the scalar reference loop, in one run.

The workload is the size of the original simulation study (4,800 episodes ×
16 noise cells × 3 assistance cells = 230,400 episodes on every trial of the
factor grid) with the paper's noise form and a decision-table lookup standing
in for the assistance (the shape the study runner will use). The scalar loop
is timed on a slice and scaled, since the whole batch takes about a minute.

    .venv/bin/python benchmarks/episodes.py
"""

from __future__ import annotations

import time

import numpy as np

from teleassist.synthetic import SyntheticUser, UserSampler, run_episode, run_episodes
from teleassist.task import build_graph, trial_grid

EPISODES_PER_CELL, CELLS = 4800, 48
NOISE = (0.1, 0.3, 0.5, 0.7)
SCALAR_SLICE = 3000


def main() -> None:
    graph = build_graph(trial_grid())
    exact = SyntheticUser.exact()
    users = [SyntheticUser((1 - a) * exact.p_ui_given_a + a / 4, (1 - b) * np.eye(4) + b / 4) for a in NOISE for b in NOISE]
    sampler = UserSampler(graph, users)
    rng = np.random.default_rng(0)
    n = EPISODES_PER_CELL * CELLS
    user = np.repeat(np.arange(CELLS), EPISODES_PER_CELL) % len(users)
    starts = graph.start_state[rng.integers(len(graph.trials), size=n)]
    table = np.broadcast_to(np.arange(4, dtype=np.int8), (len(users), graph.n_states, 4))  # pass-through decisions

    t = time.perf_counter()
    batch = run_episodes(sampler, starts, rng, users=user, assist=lambda s, phi, u: table[u, s, phi])
    vectorised = time.perf_counter() - t

    pick = np.linspace(0, n - 1, SCALAR_SLICE).astype(int)
    t = time.perf_counter()
    for i in pick:
        run_episode(sampler, int(starts[i]), rng, user=int(user[i]), assist=lambda s, phi, u: int(table[u, s, phi]))
    scalar = (time.perf_counter() - t) / SCALAR_SLICE * n

    print(f"{n} episodes, {graph.n_states} states, {len(users)} users: mean total steps {batch.total_steps.mean():.2f}")
    print(f"vectorised runner   {vectorised:8.2f} s")
    print(f"scalar loop (scaled) {scalar:7.1f} s  ({SCALAR_SLICE} episodes timed)")
    print(f"BENCH name=episodes_vectorised_230k target=- measured={vectorised:.3f} unit=s ratio={scalar / vectorised:.1f}")
    print(f"BENCH name=episodes_scalar_230k target=- measured={scalar:.1f} unit=s ratio=-")


if __name__ == "__main__":
    main()
