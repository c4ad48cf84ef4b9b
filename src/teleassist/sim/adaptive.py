"""Adaptive assistance in the simulation: one p(φm | φi) per episode, decided on and updated every step, vectorised.

The static runner looks decisions up in a :class:`~teleassist.model.assistance.DecisionTable`
built once. With adaptation every episode's model moves, so each step
computes the known-goal inference of every live episode from its own rows
(p(φi | φm, a*, mode) ∝ p(φm | φi) p(φi | a*, mode), argmax ties to the
first label, zero evidence leaves φm standing, as
:class:`~teleassist.model.inference.InferenceTables` does), decides with the
policy's own ``decide_arrays`` and the safety rules, and updates the rows
with :func:`~teleassist.model.adaptation.update_rows` from the posterior,
never from a corrected step nor from evidence the gate refuses
(:func:`~teleassist.model.adaptation.usable_evidence`). One step is one blow: one piece of evidence.
"""

from __future__ import annotations

import numpy as np

from teleassist.errors import ConfigError
from teleassist.model.adaptation import AdaptOptions, update_rows, usable_evidence
from teleassist.model.assistance import FILTERED, NO_COMMAND, OUTCOMES, PASSED, AssistancePolicy, SafetyOptions, SafetyRules
from teleassist.model.inference import normalized_entropy
from teleassist.model.priors import PROTOCOL_PROMPTS
from teleassist.task.graph import TaskGraph

SYNTHETIC_FLOOR = 0.001
"""The floor for synthetic models, which are not smoothed (a fitted model's floor is its smoothing's)."""


class AdaptiveAssist:
    """The episode runner's ``lane_assist`` for one policy: per-episode rows ``p_um`` (n, I, J), updated as the episodes run."""

    def __init__(
        self,
        graph: TaskGraph,
        policy: AssistancePolicy,
        p_ui_given_a: np.ndarray,
        p_um_given_ui: np.ndarray,
        users: np.ndarray,
        epsilon: np.ndarray,
        options: AdaptOptions,
    ) -> None:
        if not callable(getattr(policy, "decide_arrays", None)):
            raise ConfigError(f"adaptive simulation needs a policy with decide_arrays; {policy.name!r} has none")
        self.graph, self.policy, self.options = graph, policy, options
        self.p_ui = np.asarray(p_ui_given_a, dtype=np.float64)
        users = np.asarray(users, dtype=np.intp)
        self.p_um = np.array(np.asarray(p_um_given_ui, dtype=np.float64)[users])
        n_phi = len(graph.mapping.interface.actions)
        self.strength = np.full(self.p_um.shape[:2], float(options.initial_strength or PROTOCOL_PROMPTS["distortion"]))
        self.epsilon = np.asarray(epsilon, dtype=np.float64)
        self.floor = SYNTHETIC_FLOOR if options.floor is None else options.floor
        spec = graph.mapping.interface
        labels = spec.actions + spec.deadband_labels[: self.p_um.shape[2] - n_phi]
        self.rules = SafetyRules(graph.mapping, labels, SafetyOptions())
        self.learn = np.isin(np.arange(len(OUTCOMES)), [OUTCOMES.index(o) for o in options.learn_from])
        self.channel = np.array([spec.channel(label) for label in labels])
        """Per measured label (deadbands by the action they merge into): its channel ("" everywhere without channels)."""
        self.is_switch = np.array([a in graph.mapping.task.mode_switches for a in graph.mapping.task.actions])
        self._fallback = np.where(np.arange(self.p_um.shape[2]) < n_phi, np.arange(self.p_um.shape[2]), 0)

    def __call__(self, states: np.ndarray, measured: np.ndarray, users: np.ndarray, lanes: np.ndarray) -> np.ndarray:
        g = self.graph
        mode, optimal = g.mode[states].astype(np.intp), g.optimal_action[states].astype(np.intp)
        measured = np.asarray(measured, dtype=np.intp)
        has_goal = optimal >= 0
        prior = self.p_ui[users, mode, np.where(has_goal, optimal, 0)]  # (n, I)
        rows = self.p_um[lanes]  # (n, I, J)
        joint = prior * rows[np.arange(len(lanes)), :, measured]
        evidence = joint.sum(axis=-1)
        impossible = evidence <= 0.0
        posterior = np.where(impossible[:, None], 1.0 / joint.shape[1], joint / np.where(impossible, 1.0, evidence)[:, None])
        inferred = np.where(impossible, self._fallback[measured], np.argmax(posterior, axis=-1))
        entropy = normalized_entropy(posterior)
        outcome, output = self.policy.decide_arrays(  # type: ignore[attr-defined]
            measured, inferred, entropy, evidence, epsilon=self.epsilon[users]
        )
        outcome, output, _ = self.rules.apply(np.asarray(outcome), np.asarray(output), mode, measured)
        if self.policy.uses_inference:  # no optimal action (the robot cannot reach the goal from here): no command
            outcome = np.where(has_goal, outcome, FILTERED)
            output = np.where(has_goal, output, NO_COMMAND)
        else:
            outcome = np.where(has_goal, outcome, PASSED)
        planned = g.mapping.phi_of[mode, np.where(has_goal, optimal, 0)]
        crosses = self.channel[measured] != self.channel[planned]
        usable = usable_evidence(self.options, entropy, self.is_switch[np.where(has_goal, optimal, 0)], crosses)
        weight = posterior * (self.learn[outcome] & has_goal & ~impossible & usable)[:, None]
        target = np.broadcast_to(np.eye(rows.shape[2])[measured][:, None, :], rows.shape)
        o = self.options
        self.p_um[lanes], self.strength[lanes] = update_rows(
            rows, self.strength[lanes], target, weight, forgetting=o.forgetting, floor=self.floor, max_step=o.max_step
        )
        return np.where(output == NO_COMMAND, g.no_command, output)
