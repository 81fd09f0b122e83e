"""The ``workmate`` command."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

from workmate.errors import WorkmateError

app = typer.Typer(no_args_is_help=True, add_completion=False, help="Human-robot collaboration on assembly tasks.")
task_app = typer.Typer(no_args_is_help=True, help="Inspect tasks and their plan libraries.")
experiment_app = typer.Typer(no_args_is_help=True, help="Rerun the paper's experiments.")
app.add_typer(task_app, name="task")
app.add_typer(experiment_app, name="experiment")

err = Console(stderr=True)


def _fail(exc: Exception) -> typer.Exit:
    err.print(f"[red]error:[/red] {escape(str(exc))}", highlight=False)
    return typer.Exit(code=2)


@task_app.command("show")
def task_show(
    name_or_file: Annotated[str, typer.Argument(help="A built-in task (desktop_assembly, card_task) or a task file.")],
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON (with a `plans` list).")] = False,
) -> None:
    """Print a task and every plan its precedence allows."""
    from workmate.task import load_task

    try:
        task = load_task(name_or_file)
    except WorkmateError as exc:
        raise _fail(exc) from None
    if as_json:
        doc = {
            "name": task.name,
            "description": task.description,
            "motions": list(task.motions),
            "objects": list(task.objects),
            "actions": {
                a.name: {"motion": a.motion, "object": a.object, "description": a.description}
                for a in task.actions.values()
            },
            "robot_actions": {
                r.name: {"motion": r.motion, "object": r.object, "description": r.description}
                for r in task.robot_actions.values()
            },
            "subtasks": {s.name: [{"action": st.action, "needs": st.needs} for st in s.steps] for s in task.subtasks},
            "precedence": [list(p) for p in task.precedence],
            "plans": [p.to_dict() for p in task.plans],
        }
        typer.echo(json.dumps(doc, indent=2))
        return
    out = Console(highlight=False, markup=False)
    out.print(f"[bold]{task.name}[/bold]  ({task.source})")
    if task.description:
        out.print(task.description)
    out.print(f"motions: {', '.join(task.motions)}")
    out.print(f"objects: {', '.join(task.objects)}")
    out.print("subtasks:")
    for s in task.subtasks:
        steps = ", ".join(f"{st.action} (needs {st.needs})" if st.needs else st.action for st in s.steps)
        out.print(f"  {s.name}: {steps}")
    for a, b in task.precedence:
        out.print(f"  {a} before {b}")
    out.print("actions:")
    for act in task.actions.values():
        out.print(f"  {act.name} = ({act.motion}, {act.object})  {act.description}")
    for r in task.robot_actions.values():
        out.print(f"  {r.name} = robot ({r.motion}, {r.object})  {r.description}")
    out.print(f"{len(task.plans)} plans:")
    for p in task.plans:
        robot = " ".join(p.robot_actions) or "-"
        out.print(f"  {p.name}: {' -> '.join(p.subtasks)}")
        out.print(f"      human: {' '.join(p.human_actions)}   robot: {robot}")


def _progress() -> Progress:
    return Progress(
        "[progress.description]{task.description}",
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=err,
        transient=True,
    )


def _robustness(cfg: Any, as_json: bool, out: Path | None) -> dict[str, Any]:
    from workmate.experiments import robustness as rb

    with _progress() as bar:
        job = bar.add_task("robustness trials", total=None)
        result = rb.run_robustness(cfg, progress=lambda d, t: bar.update(job, completed=d, total=t))
    doc = result.to_json()
    if as_json:
        typer.echo(json.dumps(doc, indent=2))
    else:
        typer.echo(rb.format_table(result))
    if out is not None:
        paths = rb.write_report(result, out)
        err.print(f"wrote {paths['json']} and {paths['figure']}", highlight=False)
    return doc


@experiment_app.command("robustness")
def experiment_robustness(
    trials: Annotated[int, typer.Option(help="Trials per plan and delta (the paper: 15).")] = 15,
    seed: Annotated[int, typer.Option(help="Random seed; the same seed gives the same numbers.")] = 0,
    delta: Annotated[
        list[float] | None, typer.Option(help="Lower every true positive rate by this many points (repeatable).")
    ] = None,
    partial_cost: Annotated[
        float | None, typer.Option(help="Also rerun with this cost where only motion or only object agrees.")
    ] = None,
    burst_frames: Annotated[float, typer.Option(help="Mean error-run length (frames), bursty model.")] = 10.0,
    reference_rate: Annotated[
        float | None, typer.Option(help="Time-expanded plan references at this rate (Hz); default: one per action.")
    ] = None,
    time_scale: Annotated[float, typer.Option(help="Trial durations relative to the task's nominal ones.")] = 1.0,
    beta: Annotated[float | None, typer.Option(help="Posterior inverse temperature (default: calibrated).")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the results as JSON on stdout.")] = False,
    out: Annotated[Path | None, typer.Option(help="Write robustness.json (config, seed, results) and a PNG.")] = None,
    calibrate: Annotated[bool, typer.Option(help="Rerun the calibration of beta (calibration seed) instead.")] = False,
) -> None:
    """Plan recognition accuracy as motion classification degrades (paper Fig. 4)."""
    from workmate.experiments import robustness as rb

    try:
        if calibrate:
            cal = rb.calibrate_beta(reference_rate_hz=reference_rate)
            for b, ll, d, w in zip(cal.beta, cal.log_loss, cal.delay_s, cal.wrong_confident, strict=True):
                typer.echo(f"beta {b:8.0f}  log loss {ll:8.5f}  delay {d:6.2f} s  wrong+confident {100 * w:5.2f} %")
            typer.echo(f"chosen beta (smallest within 0.001 of the lowest log loss): {cal.chosen:g}")
            return
        cfg = rb.RobustnessConfig(
            trials_per_plan=trials,
            seed=seed,
            deltas=tuple(delta) if delta else rb.PAPER_DELTAS,
            partial_cost=partial_cost,
            mean_burst_frames=burst_frames,
            reference_rate_hz=reference_rate,
            durations=rb.DurationModel(time_scale=time_scale),
            beta=beta,
        )
        _robustness(cfg, as_json, out)
    except WorkmateError as exc:
        raise _fail(exc) from None


@app.command()
def demo(
    out: Annotated[Path, typer.Option(help="Report folder.")] = Path("reports/demo"),
    trials: Annotated[int, typer.Option(help="Trials per plan and delta.")] = 3,
) -> None:
    """The main job on the built-in desktop assembly (for now: the robustness experiment at a small size)."""
    from workmate.experiments import robustness as rb

    try:
        doc = _robustness(rb.RobustnessConfig(trials_per_plan=trials, partial_cost=0.5), False, out)
    except WorkmateError as exc:
        raise _fail(exc) from None
    ind = doc["independent"]
    i = ind["delta"].index(-30.0)
    typer.echo(
        f"\nAt delta = -30: plan recognition {100 * ind['pr_accuracy'][i]:.1f} % with motion classification "
        f"{100 * ind['mc_accuracy'][i]:.1f} % (independent errors; paper: above 85 %)."
    )
    typer.echo(f"Report: {out / 'robustness.json'} and {out / 'robustness.png'}")


def main() -> None:
    try:
        app()
    except KeyboardInterrupt:
        err.print("interrupted")
        sys.exit(130)
