"""A chunk of the study as a plain per-step loop through the live pipeline's scalar API: the reference and the benchmark baseline.

Every episode runs on its own through :func:`~teleassist.synthetic.episodes.run_episode`
(one scalar draw per step), and every measured action goes through
:meth:`teleassist.model.assistance.Assistant.decide`, by label, the call the
live policy service makes. The episodes see the same models, trials and
random numbers as :meth:`ChunkRunner.run <teleassist.sim.runner.ChunkRunner.run>`
(the paired stream hands episode i row i of every step's block), so the two
must agree episode by episode: that is what proves the vectorised study runs
the same model as the live pipeline.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from teleassist.model.assistance import Assistant
from teleassist.model.inference import InferenceTables
from teleassist.sim.runner import Chunk, ChunkRunner
from teleassist.synthetic.episodes import ScalarAssist, run_episode


@dataclass(frozen=True)
class Outcomes:
    """Per-episode outcomes of one condition, in episode order."""

    total_steps: np.ndarray
    reached_goal: np.ndarray
    mode_switches: np.ndarray
    interventions: np.ndarray


class _Stream:
    """Episode i's uniforms, one triple per step, behind the ``random(3)`` call that ``run_episode`` makes."""

    def __init__(self, rows: np.ndarray) -> None:
        self.rows, self.t = rows, 0

    def random(self, size: int) -> np.ndarray:
        row = self.rows[self.t]
        self.t += 1
        return row


class ScalarChunk:
    """One chunk for the scalar loop: its setup (shared with the real runner) and one :class:`Assistant` per (policy, model)."""

    def __init__(self, runner: ChunkRunner, chunk: Chunk, seed: int) -> None:
        self.runner, self.chunk = runner, chunk
        self.setup = runner.setup(chunk, seed)
        self._assistants: dict[tuple[int, int], Assistant] = {}

    def assistant(self, policy: int, user: int) -> Assistant:
        """The live pipeline's assistant of model ``user`` under policy number ``policy`` (built on first use)."""
        key = (policy, user)
        hit = self._assistants.get(key)
        if hit is None:
            s, d = self.setup, self.runner.design
            tables = InferenceTables(d.graph.mapping, s.p_ui_given_a[user], s.p_um_given_ui[user])
            hit = self._assistants[key] = Assistant(tables, self.runner.policies[policy], epsilon=float(d.configuration_epsilon[user]))
        return hit

    @property
    def assistants(self) -> int:
        """How many assistants have been built."""
        return len(self._assistants)

    def prepare(self) -> None:
        """Build every assistant the chunk's episodes use now (so a benchmark can time the loop alone)."""
        for p in range(len(self.runner.policies)):
            for user in np.unique(self.setup.configuration):
                self.assistant(p, int(user))

    def run(self, episodes: np.ndarray | None = None) -> list[Outcomes]:
        """The chunk's episodes (all, or the positions ``episodes`` within it) under each condition, one step at a time."""
        d, s, chunk = self.runner.design, self.setup, self.chunk
        graph, max_steps = d.graph, d.grid.max_steps
        task, labels = graph.mapping.task, graph.mapping.interface.actions
        picked = np.arange(chunk.episodes) if episodes is None else np.asarray(episodes)
        out = []
        for p in range(len(self.runner.policies)):

            def assist(state: int, measured: int, user: int, p: int = p) -> int:
                a = int(graph.optimal_action[state])
                decision = self.assistant(p, user).decide(
                    task.modes[graph.mode[state]], task.actions[a] if a >= 0 else None, labels[measured]
                )
                return graph.no_command if decision.output == "" else labels.index(decision.output)

            rng = np.random.default_rng(s.steps)
            blocks = np.stack([rng.random((chunk.episodes, 3)) for _ in range(max_steps)], axis=1)  # [episode, step, 3]
            hook: ScalarAssist = assist
            rows = [
                run_episode(s.sampler, int(s.starts[i]), _Stream(blocks[i]), user=int(s.configuration[i]), assist=hook, max_steps=max_steps)  # type: ignore[arg-type]
                for i in picked
            ]
            out.append(
                Outcomes(
                    *(
                        np.concatenate([getattr(r, f) for r in rows])
                        for f in ("total_steps", "reached_goal", "mode_switches", "interventions")
                    )
                )
            )
        return out


def run_chunk_scalar(runner: ChunkRunner, chunk: Chunk, seed: int, episodes: np.ndarray | None = None) -> list[Outcomes]:
    """The chunk's episodes (all, or the positions ``episodes`` within it) under each condition, one step at a time."""
    return ScalarChunk(runner, chunk, seed).run(episodes)
