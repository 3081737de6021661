"""Seed spaces of the generated scenarios: which seeds evaluation keeps to itself.

One generator seed gives one scenario (:func:`~cableroute.scenario.generate.generate_scenario`,
:func:`~cableroute.scenario.hard.generate_hard_scenario`). A benchmark is only a measure of
generalisation if no policy was trained on its scenarios, so the seeds of the ``hard`` suite
lie in a range of their own, and whatever makes training data asks :func:`is_evaluation_seed`
first and refuses such seeds.

- ``[HARD_SEED_BASE, HARD_SEED_BASE + HARD_SEED_SPAN)`` = ``[1000000, 2000000)``: the
  ``hard`` suite; its scenario ``i`` is ``hard:<HARD_SEED_BASE + i>``.
- every other seed is free for training data and everything else: the annotator's default
  seeds lie below the range, the training pipeline's from 2000000 on
  (``cableroute.training.pipeline.TRAIN_SEED_BASE``).

The ``random`` suite (``gen:<seed>``, seeds 0, 1, ...) is *not* held out: it is kept as it
was, for comparison, and measures the training distribution. Its scenarios as the README
measures them (:data:`RANDOM_BENCHMARK_SEEDS`) were never annotated for the shipped weights,
and ``cableroute annotate`` warns when asked for them.
"""

from __future__ import annotations

from collections.abc import Iterable

HARD_SEED_BASE = 1_000_000
"""First seed of the ``hard`` suite."""

HARD_SEED_SPAN = 1_000_000
"""Seeds reserved for the ``hard`` suite, from :data:`HARD_SEED_BASE`."""

EVALUATION_SEED_RANGES: dict[str, range] = {
    "hard": range(HARD_SEED_BASE, HARD_SEED_BASE + HARD_SEED_SPAN),
}
"""Seed ranges held out for evaluation, by suite."""


RANDOM_BENCHMARK_SEEDS = range(0, 200)
"""Generator seeds of the ``random`` suite's 200 scenarios in the README's results (``gen:0`` to
``gen:199``): free for training, but a policy trained on them is no longer measured there on
scenarios it has not seen."""


def random_benchmark_overlap(seeds: Iterable[int]) -> list[int]:
    """The seeds among ``seeds`` that are scenarios of the README's ``random`` benchmark."""
    if isinstance(seeds, range) and seeds.step == 1:  # without walking a long range
        r = RANDOM_BENCHMARK_SEEDS
        return list(range(max(seeds.start, r.start), min(seeds.stop, r.stop)))
    return [int(s) for s in seeds if int(s) in RANDOM_BENCHMARK_SEEDS]


def evaluation_overlap(seeds: range) -> tuple[str, range] | None:
    """The first held-out suite whose seeds ``seeds`` (step 1) reach into, with the shared
    seeds, or None."""
    for suite, held in EVALUATION_SEED_RANGES.items():
        shared = range(max(seeds.start, held.start), min(seeds.stop, held.stop))
        if len(shared):
            return suite, shared
    return None


def hard_seed(index: int) -> int:
    """Generator seed of the ``hard`` suite's scenario ``index`` (0-based)."""
    if not 0 <= index < HARD_SEED_SPAN:
        raise ValueError(f"hard scenario index must be in [0, {HARD_SEED_SPAN}), got {index}")
    return HARD_SEED_BASE + int(index)


def is_evaluation_seed(seed: int) -> bool:
    """Whether ``seed`` belongs to a held-out evaluation range (training must not use it)."""
    return any(int(seed) in r for r in EVALUATION_SEED_RANGES.values())


__all__ = [
    "EVALUATION_SEED_RANGES",
    "HARD_SEED_BASE",
    "HARD_SEED_SPAN",
    "RANDOM_BENCHMARK_SEEDS",
    "evaluation_overlap",
    "hard_seed",
    "is_evaluation_seed",
    "random_benchmark_overlap",
]
