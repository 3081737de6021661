"""What the arms' wrist sensors read against what failure mode A is judged on.

Runs episodes with arms that are *not* force-limited (their protective stop only) and records,
after every physics step while a robot holds the cable, the judge's physics quantities (largest
edge strain, largest post contact force) and, at the sensors' 100 Hz, each holding arm's true
wrist tension. Then prints:

- the relation: per band of wrist tension, the strain and post force seen with it;
- for candidate stop thresholds: of the steps that over-stretched (mode A: strain > 10 % or a
  post force > 10 N, sustained 50 ms while held), how many a stop at that tension (sustained
  ``--window`` s, with the sensor's noise model) would have caught *before* the over-stretching
  began, and how many steps without over-stretching it would have stopped needlessly.

A stop below the protective one fires before it, so up to that moment the recorded run is the
run such an arm would have made: the counts are exact for thresholds below the protective stop.

Usage::

    MUJOCO_GL=egl python benchmarks/wrist_tension.py [--policies rule,heatmap]
        [--scenarios paper-1,paper-2,paper-3,paper-4] [--generated 6] [--hard 0] [--trials 3]
        [--cable thin-rope-red]                  # every scenario with this cable preset
        [--save runs.pkl] [--load a.pkl,b.pkl]   # split the episodes over processes, then join

``--hard N`` adds N scenarios of the hard generator from the training seeds (2000000 on, never
the held-out suite); the last rows of the stop table cap the force-limited arms' stops (12 N
both holding, 6 N alone, 6 N pair load) at a cable rating.

Ends with one line of ``name=value`` pairs.
"""

from __future__ import annotations

import argparse
import os
import pickle
import sys
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

A_STRAIN = 0.10
A_FORCE = 10.0
SUSTAIN_STEPS = 25  # 50 ms at 2 ms


class Recorder:
    """Step callback: the judge's quantities every step, the arms' true wrist forces every 5th
    (the sensors' 100 Hz)."""

    def __init__(self, world):
        self.world = world
        self.t: list[float] = []
        self.held: list[bool] = []
        self.strain: list[float] = []
        self.force: list[float] = []
        self.forces: list[np.ndarray] = []
        self.sampled: list[bool] = []
        self.marks: list[float] = []

    def __call__(self, world) -> None:
        mon = world.monitor
        held = any(r.holding for r in world.robots)
        self.t.append(world.time)
        self.held.append(held)
        self.strain.append(mon._strain)
        self.force.append(mon._fixture_force)
        self.sampled.append(world._step_count % 5 == 0)
        if self.sampled[-1]:
            forces = [
                r.true_wrench()[:3] if r.holding else np.full(3, np.nan) for r in world.robots
            ]
            self.forces.append(np.concatenate(forces))
        else:
            self.forces.append(np.full(6, np.nan))

    def arrays(self) -> dict[str, np.ndarray]:
        return {
            "t": np.array(self.t),
            "held": np.array(self.held),
            "strain": np.array(self.strain),
            "force": np.array(self.force),
            "forces": np.array(self.forces).reshape(-1, 6),
            "sampled": np.array(self.sampled),
            "marks": np.array(self.marks),
        }


def onset(held: np.ndarray, over: np.ndarray) -> int | None:
    """First index of a run of SUSTAIN_STEPS held samples that are all over the limit."""
    run = 0
    for i, (h, o) in enumerate(zip(held, over, strict=True)):
        run = run + 1 if (h and o) else 0
        if run >= SUSTAIN_STEPS:
            return i - SUSTAIN_STEPS + 1
    return None


def measured(forces: np.ndarray, rng: np.random.Generator, noise) -> np.ndarray:
    """(S, 6) the two arms' force samples with the sensor's noise (a bias per arm and step,
    white noise per sample); NaN where an arm does not hold."""
    out = forces.copy()
    bias = rng.normal(0.0, noise.bias_std, 6)
    out += bias + rng.normal(0.0, noise.force_std, out.shape)
    return out


def signals(forces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per sample: the largest wrist tension of the holding arms; where both hold, the magnitude
    of the sum of their two forces (the load the held span puts on posts and table; NaN
    otherwise); and whether both hold."""
    f0, f1 = forces[:, :3], forces[:, 3:]
    tens = np.fmax(np.linalg.norm(f0, axis=1), np.linalg.norm(f1, axis=1))
    pair = np.linalg.norm(f0 + f1, axis=1)  # NaN unless both hold
    return tens, pair, np.isfinite(pair)


def first_stop(
    sig: tuple[np.ndarray, np.ndarray, np.ndarray],
    alone: float,
    both: float,
    pair_max: float,
    need: int,
) -> int | None:
    """First sample index at which a stop rule has held ``need`` samples: the tension above
    ``alone`` (one arm holding) or ``both`` (both holding), or the pair load above
    ``pair_max`` (both holding)."""
    tens, pair, two = sig
    over = np.where(two, (tens > both) | (np.nan_to_num(pair) > pair_max), tens > alone)
    run = 0
    for i, o in enumerate(over):
        run = run + 1 if o else 0
        if run >= need:
            return i
    return None


def main() -> int:
    from cableroute.evaluation.episode import run_episode
    from cableroute.execution.config import ExecutionConfig
    from cableroute.scenario.generate import generate_scenario

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policies", default="rule,heatmap")
    ap.add_argument("--scenarios", default="paper-1,paper-2,paper-3,paper-4")
    ap.add_argument("--generated", type=int, default=6, help="generated scenarios (seeds 1000+)")
    ap.add_argument("--hard", type=int, default=0, help="hard scenarios (training seeds 2000000+)")
    ap.add_argument("--cable", help="run every scenario with this cable preset")
    ap.add_argument("--trials", type=int, default=3, help="seeds per scenario")
    ap.add_argument("--window", type=float, default=0.02, help="stop sustain time, s")
    ap.add_argument("--thresholds", default="2,3,4,5,6,7,8,10,12,15")
    ap.add_argument("--save", help="write the recorded runs here (pickle)")
    ap.add_argument("--load", help="analyse these saved runs (comma-separated) instead of running")
    ap.add_argument(
        "--quick", action="store_true", help="the rule on paper-1, one trial (make bench)"
    )
    args = ap.parse_args()
    if args.quick:
        args.policies, args.scenarios, args.generated, args.hard, args.trials = (
            "rule",
            "paper-1",
            0,
            0,
            1,
        )
    if args.load:
        runs = []
        for f in args.load.split(","):
            with open(f, "rb") as fh:
                runs += pickle.load(fh)
        return analyse(runs, args, 0.0)

    from dataclasses import replace

    from cableroute.scenario.cables import get_preset
    from cableroute.scenario.hard import generate_hard_scenario
    from cableroute.scenario.io import load_scenario
    from cableroute.training.pipeline import TRAIN_SEED_BASE

    scenarios: list = [load_scenario(s) for s in args.scenarios.split(",") if s]
    scenarios += [generate_scenario(1000 + i, n_fixtures=(3, 6)) for i in range(args.generated)]
    scenarios += [generate_hard_scenario(TRAIN_SEED_BASE + i) for i in range(args.hard)]
    if args.cable:
        scenarios = [replace(sc, cable=get_preset(args.cable)) for sc in scenarios]
    config = ExecutionConfig(closed_loop=True, force_limit=False)
    runs = []
    t0 = time.perf_counter()
    for policy in args.policies.split(","):
        for sc in scenarios:
            for seed in range(args.trials):
                rec: list[Recorder] = []

                def attach(world, rec=rec):
                    r = Recorder(world)
                    rec.append(r)
                    world.add_step_callback(r)

                def mark(step, rec=rec):
                    rec[0].marks.append(rec[0].world.time)

                out = run_episode(
                    sc, policy, seed=seed, config=config, on_world=attach, on_step=mark
                )
                if not rec:
                    continue
                modes = [s.failure_mode for s in out.record.steps]
                runs.append((rec[0].arrays(), modes))
                name = sc.name
                print(
                    f"{policy} {name} s{seed}: success={out.record.success} steps={modes}",
                    file=sys.stderr,
                )
    wall = time.perf_counter() - t0
    if args.save:
        with open(args.save, "wb") as fh:
            pickle.dump(runs, fh)
    return analyse(runs, args, wall)


def analyse(runs: list, args: argparse.Namespace, wall: float) -> int:
    """Print the relations and the stop-rule table of recorded runs."""
    from cableroute.execution.config import PROTECTIVE_TENSION
    from cableroute.sim.wrist import WristNoise

    noise = WristNoise()
    need = max(1, int(round(args.window * noise.rate)))
    rng = np.random.default_rng(0)
    steps = []  # (mode-A onset sample index or None, tension, pair load) per executed step
    rel_t, rel_p, rel_s, rel_f = [], [], [], []
    for arr, _ in runs:
        sampled = np.nonzero(arr["sampled"])[0]
        bounds = np.searchsorted(arr["t"], arr["marks"])
        starts = np.concatenate([[0], bounds[:-1]])
        for a, b in zip(starts, bounds, strict=True):
            if b <= a:
                continue
            held = arr["held"][a:b]
            over = (arr["strain"][a:b] > A_STRAIN) | (arr["force"][a:b] > A_FORCE)
            o = onset(held, over)
            idx = sampled[(sampled >= a) & (sampled < b)]
            idx = idx[arr["held"][idx]]
            if idx.size == 0:
                continue
            sig = signals(measured(arr["forces"][idx], rng, noise))
            true_t, true_p, _ = signals(arr["forces"][idx])
            rel_t.append(true_t)
            rel_p.append(true_p)
            rel_s.append(arr["strain"][idx])
            rel_f.append(arr["force"][idx])
            onset_sample = None if o is None else int(np.searchsorted(idx, a + o))
            steps.append((onset_sample, sig))
    tens, pair, strain, force = (np.concatenate(x) for x in (rel_t, rel_p, rel_s, rel_f))
    print(f"\n{len(runs)} episodes, {tens.size} held sensor samples, {wall:.0f} s")

    def table(name: str, values: np.ndarray, edges: list[float]) -> None:
        print(
            f"{name:>14}{'samples':>9}{'strain p50':>11}{'p95':>7}{'post F p50':>11}{'p95':>7}{'A-level':>8}"
        )
        for lo, hi in zip(edges[:-1], edges[1:], strict=True):
            sel = np.isfinite(values) & (values >= lo) & (values < hi)
            if not sel.any():
                continue
            a_level = np.mean((strain[sel] > A_STRAIN) | (force[sel] > A_FORCE))
            label = f"{lo:g}-{hi:g}" if hi < 1e8 else f">={lo:g}"
            print(
                f"{label:>14}{sel.sum():>9}{np.median(strain[sel]):>11.3f}"
                f"{np.percentile(strain[sel], 95):>7.3f}{np.median(force[sel]):>11.1f}"
                f"{np.percentile(force[sel], 95):>7.1f}{a_level:>8.1%}"
            )

    edges = [0, 1, 2, 3, 4, 5, 6, 8, 10, 12, 15, 20, 1e9]
    table("tension N", tens, edges)
    print("(tension: the larger of the holding arms' wrist force magnitudes)")
    table("pair load N", pair, edges)
    print("(pair load: |F0 + F1| while both arms hold: what the held span rests on)")

    n_a = sum(o is not None for o, _ in steps)
    print(f"\n{len(steps)} steps, {n_a} over-stretched (mode A) without a force limit")
    print(
        f"{'tension stop':>13}{'(alone)':>8}{'pair stop':>10}{'A caught before onset':>23}"
        f"{'steps stopped, no A':>21}"
    )
    rules = [(t, t, np.inf) for t in (3, 4, 5, 6, 8, 10, 12, 15)]
    rules += [(t, t, p) for t in (10, 12, 15) for p in (4, 6, 8)]
    rules += [(12, a, p) for a in (5, 6, 7, 8) for p in (6, 7)]
    rules += [(min(12, c), min(6, c), 6) for c in (2, 3, 4, 5, 7, 8, 10)]  # the defaults, capped
    summary = {}
    for both, alone, p_max in rules:
        caught = needless = 0
        for o, sig in steps:
            stop = first_stop(sig, alone, both, p_max, need)
            if o is not None:
                caught += stop is not None and stop < o
            else:
                needless += stop is not None
        summary[(alone, both, p_max)] = (caught, needless)
        p_txt = "-" if not np.isfinite(p_max) else f"{p_max:g}"
        print(
            f"{both:>13g}{alone:>8g}{p_txt:>10}{f'{caught}/{n_a}':>23}"
            f"{f'{needless}/{len(steps) - n_a}':>21}"
        )
    line = " ".join(
        f"caught_{a:g}_{b:g}_{'-' if not np.isfinite(p) else f'{p:g}'}={c}/{n_a}"
        for (a, b, p), (c, _) in summary.items()
    )
    print(
        f"episodes={len(runs)} steps={len(steps)} mode_a_steps={n_a} protective_N={PROTECTIVE_TENSION:g} {line}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
