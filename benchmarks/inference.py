"""Cost of one assistance decision through the scalar API, and batch throughput, against bare computations in the same run.

Targets (issue 3): <= 5 µs per scalar decision; >= 1 M decisions/s in batch.
Baselines, measured here in the same process: the known-goal posterior with its
argmax and normalised entropy computed directly with numpy on 4-element arrays,
and the same in pure Python. Ratios are scalar cost / baseline cost (below 1
means the tabulated path is cheaper than computing the posterior at all).

    .venv/bin/python benchmarks/inference.py [--lanes N] [--models K]
"""

from __future__ import annotations

import argparse
import math
import time
import timeit
from collections.abc import Callable

import numpy as np

from teleassist.model.assistance import Assistant, DecisionTable, SafetyOptions
from teleassist.model.inference import InferenceTables
from teleassist.model.noise import synthetic_arrays, synthetic_model
from teleassist.model.vocabulary import SNP_POINT_ROBOT
from teleassist.plugins.assistance import CORRECTIVE, FILTER


def per_call(fn: Callable[[], object], calls: int, repeat: int = 7) -> float:
    """Best-of-``repeat`` seconds per call over ``calls`` calls."""
    return min(timeit.repeat(fn, number=calls, repeat=repeat)) / calls


def bench(name: str, target: str, measured: float, unit: str, ratio: float | None) -> None:
    print(f"BENCH name={name} target={target} measured={measured:.4g} unit={unit} ratio={'-' if ratio is None else f'{ratio:.3g}'}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lanes", type=int, default=1_000_000, help="lanes per batch call (default 1000000)")
    parser.add_argument(
        "--models", type=int, default=230_400, help="stacked models for the table-build and stacked-lookup figures (default 230400)"
    )
    args = parser.parse_args()

    model = synthetic_model("argallab-2020", 0.3, 0.3, seed=7)
    tables = InferenceTables.from_model(model)
    assistant = Assistant(tables, CORRECTIVE)
    task, labels = SNP_POINT_ROBOT.task, SNP_POINT_ROBOT.interface.actions
    rng = np.random.default_rng(1)
    n_inputs = 1024
    inputs = [
        (task.modes[m], task.actions[a], labels[j])
        for m, a, j in zip(rng.integers(0, 3, n_inputs), rng.integers(0, 4, n_inputs), rng.integers(0, 4, n_inputs))
    ]
    idx = [(task.modes.index(m), task.actions.index(a), labels.index(j)) for m, a, j in inputs]
    ui, um = model.p_ui_given_a, model.p_um_given_ui
    ui_list, um_list = ui.tolist(), um.tolist()
    log2n = math.log2(4)

    def numpy_posterior(k: int) -> tuple[int, float]:
        m, a, j = idx[k]
        w = um[:, j] * ui[m, a]
        p = w / w.sum()
        return int(np.argmax(p)), float(-(p * np.log2(p + 1e-300)).sum() / log2n)

    def python_posterior(k: int) -> tuple[int, float]:
        m, a, j = idx[k]
        row = ui_list[m][a]
        w = [um_list[i][j] * row[i] for i in range(4)]
        total = w[0] + w[1] + w[2] + w[3]
        p = [x / total for x in w]
        best = max(range(4), key=p.__getitem__)
        return best, -sum(x * math.log2(x + 1e-300) for x in p) / log2n

    counter = iter(range(10**12))

    def cycle(fn: Callable[[int], object]) -> Callable[[], object]:
        return lambda: fn(next(counter) % n_inputs)

    calls = 100_000
    t_numpy = per_call(cycle(numpy_posterior), calls // 10)
    t_python = per_call(cycle(python_posterior), calls)
    decide = assistant.decide
    t_decide = per_call(cycle(lambda k: decide(*inputs[k])), calls)
    capped = Assistant(tables, CORRECTIVE, safety=SafetyOptions(same_channel=True, no_motion_to_switch=True, max_per_event=3))
    t_capped = per_call(cycle(lambda k: capped.decide(*inputs[k], event_id=k // 8)), calls)
    known_goal = tables.known_goal
    t_infer = per_call(cycle(lambda k: known_goal(*inputs[k])), calls)
    decision = decide(*inputs[0])
    t_message = per_call(lambda: decision.to_message(interface="snp", event_id=3, seq=1, t_ns=1), calls // 10)
    prior = np.array([0.4, 0.3, 0.2, 0.1])
    t_full = per_call(cycle(lambda k: assistant.decide_full(inputs[k][0], inputs[k][2], prior)), calls // 20)

    print(f"known-goal posterior + argmax + entropy, bare numpy:       {t_numpy * 1e6:8.3f} µs")
    print(f"known-goal posterior + argmax + entropy, bare pure Python: {t_python * 1e6:8.3f} µs")
    print(
        f"Assistant.decide (corrective, explained decision):         {t_decide * 1e6:8.3f} µs  ({t_numpy / t_decide:.0f}x faster than numpy)"
    )
    print(f"Assistant.decide with every safety option on:              {t_capped * 1e6:8.3f} µs")
    print(f"InferenceTables.known_goal (explained inference):          {t_infer * 1e6:8.3f} µs")
    print(f"Decision.to_message (AssistanceDecision Struct):           {t_message * 1e6:8.3f} µs")
    print(f"Assistant.decide_full (paper eq. 6, not tabulated):        {t_full * 1e6:8.3f} µs")
    bench("inference.scalar_decision", "<=5us", t_decide * 1e6, "us", t_decide / t_numpy)
    bench("inference.scalar_decision_safety", "<=5us", t_capped * 1e6, "us", t_capped / t_numpy)
    bench("inference.scalar_vs_pure_python", "-", t_decide * 1e6, "us", t_decide / t_python)
    bench("inference.full_form_decision", "-", t_full * 1e6, "us", t_full / t_numpy)

    n = args.lanes
    mode, action, measured = rng.integers(0, 3, n), rng.integers(0, 4, n), rng.integers(0, 4, n)
    table = assistant.table
    t_batch = per_call(lambda: table.lookup(mode, action, measured), 1, repeat=9)
    t_batch_infer = per_call(lambda: tables.known_goal_batch(mode, action, measured), 1, repeat=9)
    print(f"\nDecisionTable.lookup, {n:,} lanes, one model:  {n / t_batch / 1e6:8.1f} M decisions/s ({t_batch * 1e3:.1f} ms)")
    print(f"InferenceTables.known_goal_batch, {n:,} lanes:  {n / t_batch_infer / 1e6:8.1f} M inferences/s")
    t_loop = per_call(cycle(numpy_posterior), calls // 10)
    bench("inference.batch_decisions", ">=1e6/s", n / t_batch, "decisions/s", (n / t_batch) / (1 / t_loop))

    K = args.models
    t0 = time.perf_counter()
    p_ui, p_um = synthetic_arrays("argallab-2020", 0.5, 0.5, count=K, seed=3)
    t_synth = time.perf_counter() - t0
    t0 = time.perf_counter()
    stack = InferenceTables(SNP_POINT_ROBOT, p_ui, p_um)
    stacked = DecisionTable(stack, FILTER, epsilon=np.linspace(0.5, 0.9, K))
    t_build = time.perf_counter() - t0
    lanes = rng.integers(0, K, n)
    t_stacked = per_call(lambda: stacked.lookup(mode, action, measured, lanes), 1, repeat=9)
    print(f"\n{K:,} synthetic models: drawn in {t_synth:.2f} s, inference + decision tables built in {t_build:.2f} s")
    print(f"DecisionTable.lookup, {n:,} lanes over {K:,} stacked models: {n / t_stacked / 1e6:8.1f} M decisions/s")
    bench("inference.stacked_batch_decisions", ">=1e6/s", n / t_stacked, "decisions/s", t_stacked / t_batch)
    bench("inference.stacked_table_build", "-", t_build, "s", None)


if __name__ == "__main__":
    main()
