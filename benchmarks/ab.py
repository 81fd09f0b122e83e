"""Interleaved A/B runs of the whole loop: two commits, one process after the other, the same episodes.

This VM's speed drifts by a third within an hour, and the load columns of ``benchmarks/run.py`` do not see it.
Runs that alternate between two versions of the code share the drift, so their ratio says what the code did:

    .venv/bin/python benchmarks/ab.py 2d55cec            # that commit against the working tree
    .venv/bin/python benchmarks/ab.py 2d55cec 41322a7 --pairs 4

Each run is one process with ``PYTHONPATH`` at a git worktree of its commit (the working tree for ``AFTER`` left
out), which steps the desktop-assembly episodes of benchmark section 6 (proposed robot, prediction on, seed (98,
r) for subject S(r+1) and plan P(r+1)), without and then with the MCAP log, and reports the median of
``Episode.step``. The order of the two alternates from pair to pair.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent

# what one run does, in its own process (the code under test on PYTHONPATH)
_RUN = """
import gc, json, sys, tempfile, time
from pathlib import Path
import numpy as np
from workmate.episode import Episode, EpisodeConfig
from workmate.logs import EpisodeMcapWriter
from workmate.scene import load_scene
from workmate.sim import SUBJECTS
from workmate.task import load_task
task, scene = load_task("desktop_assembly"), load_scene("desktop_cell")
out = {}
with tempfile.TemporaryDirectory() as tmp:
    for log in (False, True):
        steps = []
        for r in range(int(sys.argv[1])):
            ep = Episode(task, scene, SUBJECTS[r % 8], r % 6, (98, r), EpisodeConfig(), radius=np.full(10, 0.08))
            if log:
                w = EpisodeMcapWriter(Path(tmp) / f"{r}.mcap")
                ep._mcap = w
                ep.system.attach(w)
            gc.collect()
            while True:
                t0 = time.perf_counter_ns()
                if not ep.step():
                    break
                steps.append(time.perf_counter_ns() - t0)
            if log:
                w.close()
        out["log" if log else "loop"] = float(np.median(steps)) / 1e3
print(json.dumps(out))
"""


def _run(src: Path, episodes: int) -> dict[str, float]:
    env = dict(os.environ, PYTHONPATH=str(src))
    done = subprocess.run(
        [sys.executable, "-c", _RUN, str(episodes)], env=env, capture_output=True, text=True, check=False
    )
    if done.returncode != 0:
        raise SystemExit(f"the run on {src} failed:\n{done.stderr[-2000:]}")
    result: dict[str, float] = json.loads(done.stdout.strip().splitlines()[-1])
    return result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0] if __doc__ else None)
    parser.add_argument("before", help="the commit to compare against")
    parser.add_argument("after", nargs="?", help="the commit to compare (default: the working tree)")
    parser.add_argument("--pairs", type=int, default=3, help="pairs of runs (default 3)")
    parser.add_argument("--episodes", type=int, default=2, help="episodes per run, S1.. (default 2)")
    args = parser.parse_args(argv)
    if args.pairs < 1 or args.episodes < 1:
        parser.error("--pairs and --episodes must be at least 1")
    with tempfile.TemporaryDirectory() as tmp:
        trees: dict[str, Path] = {}
        try:
            for label, rev in (("before", args.before), ("after", args.after)):
                if rev is None:
                    trees[label] = ROOT / "src"
                    continue
                wt = Path(tmp) / label
                add = ["git", "-C", str(ROOT), "worktree", "add", "-f", "--detach", "-q", str(wt), rev]
                done = subprocess.run(add, capture_output=True, text=True, check=False)
                if done.returncode != 0:
                    raise SystemExit(f"benchmarks/ab.py: no worktree of {rev!r}: {done.stderr.strip()}")
                trees[label] = wt / "src"
            runs: dict[str, list[dict[str, float]]] = {"before": [], "after": []}
            for k in range(args.pairs):
                for label in ("before", "after") if k % 2 == 0 else ("after", "before"):
                    runs[label].append(_run(trees[label], args.episodes))
                    r = runs[label][-1]
                    print(f"pair {k + 1} {label:<6} loop {r['loop']:7.1f} us, with the log {r['log']:7.1f} us")
        finally:
            for src in trees.values():
                if src != ROOT / "src":
                    subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(src.parent)],
                                   check=False)  # fmt: skip
    before, after = runs["before"], runs["after"]
    loop = np.array([a["loop"] / b["loop"] for a, b in zip(after, before, strict=True)])
    added_b = [r["log"] - r["loop"] for r in before]
    added_a = [r["log"] - r["loop"] for r in after]
    print(f"\n{args.after or 'working tree'} against {args.before}, {args.pairs} pairs of {args.episodes} episodes:")
    print(f"  loop median: {min(r['loop'] for r in before):.0f}-{max(r['loop'] for r in before):.0f} us before, "
          f"{min(r['loop'] for r in after):.0f}-{max(r['loop'] for r in after):.0f} us after; after / before "
          f"{loop.min():.3f}-{loop.max():.3f}")  # fmt: skip
    print(f"  the MCAP log adds: {min(added_b):.0f}-{max(added_b):.0f} us before, "
          f"{min(added_a):.0f}-{max(added_a):.0f} us after")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
