"""The desktop assembly in the closed loop, its plans listed against recognized over the lattice (issue 17).

The same 48 episodes (subjects S1..S8, plans P1..P6, seed ``(SEED, subject, plan)``, the proposed robot) with the
task as shipped and with ``inference: lattice``; prints both, the paired difference of completion times with a
Wilcoxon test, and the tools carried back. About 5 minutes on one core::

    .venv/bin/python benchmarks/lattice_loop.py [--json FILE]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from scipy.stats import wilcoxon

from workmate.episode import Episode, EpisodeConfig
from workmate.scene import load_scene
from workmate.sim import SUBJECTS
from workmate.task import load_task
from workmate.task.plans import plan_of

SEED = 7


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0] if __doc__ else None)
    parser.add_argument("--json", type=Path, metavar="FILE", help="also write the numbers to FILE as JSON")
    args = parser.parse_args(argv)
    task, scene = load_task("desktop_assembly"), load_scene("desktop_cell")
    lattice = dataclasses.replace(task, inference="lattice")
    rows: dict[str, list[dict[str, float]]] = {"plans": [], "lattice": []}
    for si, subject in enumerate(SUBJECTS):
        for g, plan in enumerate(task.plans):
            for name, t, p in (("plans", task, g), ("lattice", lattice, plan_of(lattice, plan.subtasks))):
                m = Episode(t, scene, subject, p, (SEED, si, g), EpisodeConfig(mode="proposed")).run().metrics
                rows[name].append({"completion": m.completion_time, "finished": m.finished,
                                   "carried_back": m.carried_back, "recoveries": m.recoveries,
                                   "contacts": m.collisions, "pr": m.pr_accuracy})  # fmt: skip
    a = np.array([r["completion"] for r in rows["plans"]])
    b = np.array([r["completion"] for r in rows["lattice"]])
    out = {
        name: {
            "completion_mean": float(np.mean([r["completion"] for r in rs])),
            "completion_std": float(np.std([r["completion"] for r in rs])),
            **{k: int(sum(r[k] for r in rs)) for k in ("finished", "carried_back", "recoveries", "contacts")},
        }
        for name, rs in rows.items()
    }
    diff = b - a
    out["paired"] = {
        "episodes": len(a),
        "mean_difference_s": float(diff.mean()),
        "median_difference_s": float(np.median(diff)),
        "wilcoxon_p": float(wilcoxon(b, a).pvalue) if np.any(diff != 0) else 1.0,
    }
    print(f"desktop assembly, proposed robot, {len(a)} episodes (S1..S8 x P1..P6, seed ({SEED}, subject, plan))")
    for name in ("plans", "lattice"):
        r = out[name]
        print(f"  {name:<8} completion {r['completion_mean']:.1f} +- {r['completion_std']:.1f} s, finished "
              f"{r['finished']}, carried back {r['carried_back']}, recoveries {r['recoveries']}, contacts "
              f"{r['contacts']}")  # fmt: skip
    p = out["paired"]
    print(f"  lattice - plans: mean {p['mean_difference_s']:+.2f} s, median {p['median_difference_s']:+.2f} s, "
          f"Wilcoxon p = {p['wilcoxon_p']:.2f}")  # fmt: skip
    if args.json is not None:
        args.json.write_text(json.dumps(out, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
