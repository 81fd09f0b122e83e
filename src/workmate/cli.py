"""The ``workmate`` command."""

from __future__ import annotations

import json
import math
import os
import sys
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

from workmate.errors import ConfigError, WorkmateError
from workmate.planning import DEFAULT_THRESHOLD

app = typer.Typer(no_args_is_help=True, add_completion=False, help="Human-robot collaboration on assembly tasks.")
task_app = typer.Typer(no_args_is_help=True, help="Inspect tasks and their plan libraries.")
#: Default worker processes of the experiments: the machine's cores.
CORES = os.cpu_count() or 1
JOBS_HELP = "Worker processes (default: the machine's cores); the result does not depend on it."
experiment_app = typer.Typer(no_args_is_help=True, help="Rerun the paper's experiments.")
train_app = typer.Typer(no_args_is_help=True, help="Train the learned models.")
app.add_typer(task_app, name="task")
app.add_typer(experiment_app, name="experiment")
app.add_typer(train_app, name="train")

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


def _plan_config(paper_reference: bool) -> Any:
    from workmate.recognition.plan_inference import PlanInferenceConfig
    from workmate.recognition.recognizer import DEFAULT_REFERENCE_RATE_HZ

    return PlanInferenceConfig(reference_rate_hz=None if paper_reference else DEFAULT_REFERENCE_RATE_HZ)


PAPER_REFERENCE_HELP = "Use the paper's one-element-per-action plan reference instead of the time-expanded one."


@experiment_app.command("recognition")
def experiment_recognition(
    seed: Annotated[int, typer.Option(help="Random seed of the simulated trials.")] = 0,
    subject: Annotated[list[str] | None, typer.Option(help="Evaluate only these subjects (repeatable).")] = None,
    trials: Annotated[int, typer.Option(help="Trials per subject (one plan each, in turn).")] = 6,
    model: Annotated[Path | None, typer.Option(help="A motion model file (default: the shipped one).")] = None,
    paper_reference: Annotated[bool, typer.Option(help=PAPER_REFERENCE_HELP)] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print the results as JSON on stdout.")] = False,
    out: Annotated[Path | None, typer.Option(help="Write recognition.json (config, seed, results).")] = None,
) -> None:
    """Simulated Table I: MC and PR accuracy per subject, action accuracy before and after correction."""
    from workmate.experiments import recognition as rc
    from workmate.recognition.recognizer import RecognizerConfig

    try:
        kwargs: dict[str, Any] = {} if not subject else {"subjects": tuple(subject)}
        cfg = rc.RecognitionConfig(
            seed=seed,
            trials_per_subject=trials,
            model=None if model is None else str(model),
            recognizer=RecognizerConfig(plan=_plan_config(paper_reference)),
            **kwargs,
        )
        with _progress() as bar:
            job = bar.add_task("recognition trials", total=None)
            result = rc.run_recognition(cfg, progress=lambda d, t: bar.update(job, completed=d, total=t))
    except WorkmateError as exc:
        raise _fail(exc) from None
    typer.echo(json.dumps(result.to_json(), indent=2) if as_json else rc.format_table(result))
    if out is not None:
        err.print(f"wrote {rc.write_report(result, out)}", highlight=False)


@experiment_app.command("card-task")
def experiment_card_task(
    seed: Annotated[int, typer.Option(help="Random seed (training and clip chaining).")] = 0,
    data: Annotated[Path | None, typer.Option(help="human_kinect_traj.npz (default: look for shared/data).")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the results as JSON on stdout.")] = False,
    out: Annotated[Path | None, typer.Option(help="Write card_task.json (config, seed, results).")] = None,
) -> None:
    """Real recordings: actor A trains, actor B (a new person) is recognized."""
    from workmate.errors import DataNotFoundError
    from workmate.experiments import card_task as ct

    cfg = ct.CardTaskConfig(seed=seed, data=None if data is None else str(data))
    try:
        result = ct.run_card_task(cfg)
    except DataNotFoundError as exc:
        err.print(f"skipped: the card-task recordings are not available ({escape(str(exc))})", highlight=False)
        return
    except WorkmateError as exc:
        raise _fail(exc) from None
    typer.echo(json.dumps(result.to_json(), indent=2) if as_json else ct.format_table(result))
    if out is not None:
        err.print(f"wrote {ct.write_report(result, cfg, out)}", highlight=False)


@train_app.command("motion")
def train_motion(
    out: Annotated[Path, typer.Option(help="Where to write the model (.npz, weights only).")] = Path(
        "desktop_motion.npz"
    ),
    seed: Annotated[int, typer.Option(help="Seed of the simulated subjects, trials and training.")] = 0,
    subjects: Annotated[int, typer.Option(help="Simulated training subjects (none of S1..S8).")] = 16,
    trials: Annotated[int, typer.Option(help="Trials per training subject.")] = 3,
    epochs: Annotated[int, typer.Option(help="Training epochs (the best on validation subjects is kept).")] = 30,
    recording: Annotated[
        list[Path] | None,
        typer.Option(help="Train on these labelled recordings (.npz/.csv with per-frame motion) instead."),
    ] = None,
    features: Annotated[str, typer.Option(help="Feature set for recordings: full or wrist.")] = "full",
) -> None:
    """Train the LSTM motion classifier (the shipped default: `workmate train motion --seed 0`)."""
    from workmate.experiments import recognition as rc
    from workmate.recognition.motion import save_motion_model

    try:
        if recording:
            model = rc.train_motion_from_recordings(recording, features=features, epochs=epochs, seed=seed)
        else:
            cfg = rc.TrainingConfig(seed=seed, subjects=subjects, trials_per_subject=trials, epochs=epochs)
            model = rc.train_default_motion_model(cfg)
        save_motion_model(model, out)
    except WorkmateError as exc:
        raise _fail(exc) from None
    info = model.info
    typer.echo(f"wrote {out}: {info.get('description', '')}; validation accuracy {info.get('valid_accuracy', 'n/a')}")


@train_app.command("trajectory")
def train_trajectory(
    out: Annotated[Path, typer.Option(help="Where to write the model (.npz, weights only).")] = Path(
        "desktop_trajectory.npz"
    ),
    seed: Annotated[int, typer.Option(help="Seed of the simulated subjects, trials and training.")] = 0,
    subjects: Annotated[int, typer.Option(help="Simulated training subjects (none of S1..S8).")] = 12,
    trials: Annotated[int, typer.Option(help="Trials per training subject.")] = 2,
    epochs: Annotated[int, typer.Option(help="Training epochs (the best on validation subjects is kept).")] = 60,
    recording: Annotated[
        list[Path] | None,
        typer.Option(help="Train on these recordings (.npz/.csv; labels optional) instead; the last validates."),
    ] = None,
) -> None:
    """Train the trajectory transition network (the shipped default: `workmate train trajectory --seed 0`)."""
    from workmate.experiments import prediction as pr
    from workmate.prediction.modelfile import save_trajectory_model

    try:
        if recording:
            model = pr.train_from_recordings(recording, epochs=epochs, seed=seed)
        else:
            cfg = pr.PredictionConfig(seed=seed, train_subjects=subjects, trials_per_subject=trials, epochs=epochs)
            model = pr.train_desktop_trajectory_model(cfg)
        save_trajectory_model(model, out)
    except WorkmateError as exc:
        raise _fail(exc) from None
    typer.echo(f"wrote {out}: {model.info.get('description', '')}")


@experiment_app.command("prediction")
def experiment_prediction(
    seed: Annotated[int, typer.Option(help="Random seed of the simulated trials and the card-task training.")] = 0,
    trials: Annotated[int, typer.Option(help="Evaluation trials per simulated subject.")] = 2,
    card_task: Annotated[bool, typer.Option(help="Also evaluate on the card-task recordings (if present).")] = True,
    model: Annotated[Path | None, typer.Option(help="A trajectory model file (default: the shipped one).")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the results as JSON on stdout.")] = False,
    out: Annotated[Path | None, typer.Option(help="Write prediction.json and a PNG of one episode.")] = None,
) -> None:
    """Trajectory prediction 1 s ahead, with and without online adaptation, simulated and real."""
    from workmate.experiments import prediction as pr

    cfg = pr.PredictionConfig(
        seed=seed, eval_trials_per_subject=trials, card_task=card_task, model=None if model is None else str(model)
    )
    try:
        result, figure = pr.run_prediction(cfg)
    except WorkmateError as exc:
        raise _fail(exc) from None
    typer.echo(json.dumps(result.to_json(), indent=2) if as_json else pr.format_table(result))
    if out is not None:
        paths = pr.write_report(result, cfg, figure, out)
        err.print(f"wrote {paths['json']} and {paths['figure']}", highlight=False)


@experiment_app.command("safety")
def experiment_safety(
    trials: Annotated[int, typer.Option(help="Normal-worker trials per condition (the paper: 72).")] = 24,
    aggressive_trials: Annotated[int, typer.Option(help="Aggressive-worker trials per condition (the paper: 100).")] = (
        100
    ),
    seed: Annotated[int, typer.Option(help="Random seed of the workers, sensor and lunges.")] = 0,
    jobs: Annotated[int, typer.Option(help=JOBS_HELP)] = CORES,
    as_json: Annotated[bool, typer.Option("--json", help="Print the summary as JSON on stdout.")] = False,
    out: Annotated[Path | None, typer.Option(help="Write safety.json and safety_distance.png here.")] = None,
) -> None:
    """H1: minimum distance and collisions, normal and aggressive workers, trajectory prediction on and off."""
    from rich.progress import Progress

    from workmate.experiments import safety as sf

    try:
        cfg = sf.SafetyConfig(trials=trials, aggressive_trials=aggressive_trials, seed=seed)
        with Progress(console=err, transient=True) as bar:
            task_id = bar.add_task("safety trials", total=None)
            result = sf.run_safety(cfg, jobs=jobs, progress=lambda d, n: bar.update(task_id, completed=d, total=n))
    except WorkmateError as exc:
        raise _fail(exc) from None
    typer.echo(json.dumps(result.to_json(), indent=2) if as_json else sf.format_table(result))
    if out is not None:
        path = sf.write_report(result, out)
        err.print(f"wrote {path} and {out / 'safety_distance.png'}", highlight=False)


@experiment_app.command("efficiency")
def experiment_efficiency(
    subjects: Annotated[int, typer.Option(help="Subjects, the first n of S1..S8.")] = 8,
    trials: Annotated[int, typer.Option(help="Trials per subject and group (the paper: 3).")] = 3,
    threshold: Annotated[float, typer.Option(help="Algorithm 1's threshold.")] = DEFAULT_THRESHOLD,
    sweep: Annotated[
        str, typer.Option(help="Comma-separated thresholds for the sensitivity run (e.g. 0.5,0.6,0.7,0.8,0.9).")
    ] = "",
    sweep_trials: Annotated[int, typer.Option(help="Trials per subject at each sweep threshold.")] = 1,
    seed: Annotated[int, typer.Option(help="Random seed of the workers, their plans and the sensor.")] = 0,
    jobs: Annotated[int, typer.Option(help=JOBS_HELP)] = CORES,
    as_json: Annotated[bool, typer.Option("--json", help="Print the summary as JSON on stdout.")] = False,
    out: Annotated[Path | None, typer.Option(help="Write efficiency.json and efficiency.png here.")] = None,
) -> None:
    """H2: completion time of the six groups (plan recognition 0/1/2 x trajectory prediction off/on)."""
    from rich.progress import Progress

    from workmate.experiments import efficiency as ef

    try:
        try:
            ths = tuple(float(x) for x in sweep.split(",") if x.strip())
        except ValueError:
            raise ConfigError(f"--sweep: {sweep!r} given, comma-separated numbers in (0, 1] expected") from None
        cfg = ef.EfficiencyExperimentConfig(
            subjects=subjects,
            trials_per_subject=trials,
            seed=seed,
            threshold=threshold,
            sweep=ths,
            sweep_trials_per_subject=sweep_trials,
        )
        with Progress(console=err, transient=True) as bar:
            task_id = bar.add_task("episodes", total=None)
            result = ef.run_efficiency(cfg, jobs=jobs, progress=lambda d, n: bar.update(task_id, completed=d, total=n))
    except WorkmateError as exc:
        raise _fail(exc) from None
    typer.echo(json.dumps(result.to_json(), indent=2) if as_json else ef.format_table(result))
    if out is not None:
        path = ef.write_report(result, out)
        err.print(f"wrote {path} and {out / 'efficiency.png'}", highlight=False)


@app.command()
def recognize(
    recording: Annotated[Path, typer.Argument(help="A recording (.npz or .csv; see workmate.perception.files).")],
    task: Annotated[str, typer.Option(help="A built-in task or a task file.")] = "desktop_assembly",
    scene: Annotated[str, typer.Option(help="A built-in scene or a scene file (object start positions).")] = (
        "desktop_cell"
    ),
    model: Annotated[Path | None, typer.Option(help="A motion model file (default: the shipped one).")] = None,
    paper_reference: Annotated[bool, typer.Option(help=PAPER_REFERENCE_HELP)] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print every frame as JSON on stdout.")] = False,
) -> None:
    """Recognize a recording frame by frame: motion, object, action, plan, corrected action."""
    from workmate.perception.files import load_recording
    from workmate.recognition.motion import default_motion_model, load_motion_model
    from workmate.recognition.recognizer import Recognizer, RecognizerConfig
    from workmate.scene.model import load_scene
    from workmate.task import load_task

    try:
        t = load_task(task)
        cell = load_scene(scene)
        m = load_motion_model(model) if model else default_motion_model()
        config = RecognizerConfig(plan=_plan_config(paper_reference))
        rec = Recognizer(t, cell.object_positions, m, config, handover=cell.handover)
        data = load_recording(recording)
    except WorkmateError as exc:
        raise _fail(exc) from None
    rows: list[dict[str, Any]] = []
    for frame in data.frames():
        out = rec.step(frame)
        if out is None:
            continue
        best, second = out.best.best_plans
        rows.append(
            {
                "t": out.t,
                "motion": out.motion,
                "object": out.object,
                "corrected_action": out.corrected_action.name,
                "best_plan": best.name,
                "best_probability": out.plan.best_probability,
                "second_plan": None if second is None else second.name,
                "stale": out.stale,
            }
        )
    stats = rec.stats.to_dict()
    if as_json:
        typer.echo(json.dumps({"task": t.name, "frames": rows, "stream": stats}, indent=2))
        return
    previous = None
    for r in rows:
        key = (r["motion"], r["object"], r["corrected_action"], r["best_plan"])
        if key != previous:
            typer.echo(
                f"{r['t']:8.2f} s  {r['motion']:<10} {r['object']:<14} -> {r['corrected_action']:<6} "
                f"plan {r['best_plan']} ({100 * r['best_probability']:.0f} %)"
            )
            previous = key
    typer.echo(f"{len(rows)} frames recognized; stream: {rec.stats.summary()}")


@app.command()
def episode(
    task: Annotated[str, typer.Option(help="A built-in task or a task file.")] = "desktop_assembly",
    scene: Annotated[str, typer.Option(help="A built-in scene or a scene file.")] = "desktop_cell",
    subject: Annotated[str, typer.Option(help="The simulated worker: S1..S8.")] = "S1",
    plan: Annotated[str, typer.Option(help="The plan the worker follows (a name from `workmate task show`).")] = "P1",
    mode: Annotated[str, typer.Option(help="Planner: reactive, oracle or proposed.")] = "proposed",
    prediction: Annotated[bool, typer.Option(help="Trajectory prediction on or off.")] = True,
    threshold: Annotated[float, typer.Option(help="Algorithm 1's threshold.")] = DEFAULT_THRESHOLD,
    seed: Annotated[int, typer.Option(help="Seed of the worker and the sensor.")] = 0,
    motion_model: Annotated[Path | None, typer.Option(help="A motion model file (default: the shipped one).")] = None,
    trajectory_model: Annotated[
        Path | None, typer.Option(help="A trajectory model file (default: the shipped one).")
    ] = None,
    mcap: Annotated[Path | None, typer.Option(help="Write the episode as MCAP (ROS 2 messages) here.")] = None,
    log: Annotated[Path | None, typer.Option(help="Write the whole episode log as JSON here.")] = None,
    record: Annotated[
        Path | None,
        typer.Option(help="Save the frames the system received as a recording (.npz) for `workmate run`."),
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the metrics as JSON on stdout.")] = False,
) -> None:
    """Run one collaborative episode: a simulated worker, the recognizer, the planner and the robot."""
    from dataclasses import asdict

    from workmate.episode import Episode, EpisodeConfig
    from workmate.perception.files import save_recording
    from workmate.prediction.modelfile import load_trajectory_model
    from workmate.recognition.motion import load_motion_model
    from workmate.scene import load_scene
    from workmate.sim import SUBJECTS
    from workmate.system import MODES
    from workmate.task import load_task

    try:
        t = load_task(task)
        cell = load_scene(scene)
        by_name = {s.name: s for s in SUBJECTS}
        if subject not in by_name:
            raise ConfigError(f"--subject {subject!r}: unknown; allowed: {', '.join(by_name)}")
        plans = {p.name: p.index for p in t.plans}
        if plan not in plans:
            raise ConfigError(f"--plan {plan!r}: task {t.name!r} has no such plan; allowed: {', '.join(plans)}")
        if mode not in MODES:
            raise ConfigError(f"--mode {mode!r}: allowed: {', '.join(MODES)}")
        cfg = EpisodeConfig(mode=mode, prediction=prediction, threshold=threshold)  # type: ignore[arg-type]
        ep = Episode(
            t,
            cell,
            by_name[subject],
            plans[plan],
            (seed,),
            cfg,
            motion_model=load_motion_model(motion_model) if motion_model else None,
            trajectory_model=load_trajectory_model(trajectory_model) if trajectory_model else None,
        )
        try:
            result = ep.run(mcap=mcap)
        finally:
            if log is not None:  # also after an interruption: everything up to it
                log.write_text(json.dumps(ep.log.to_json()) + "\n")
            if record is not None and ep.arrived:
                save_recording(ep.recording(), record)
    except WorkmateError as exc:
        raise _fail(exc) from None
    m = result.metrics
    if as_json:
        typer.echo(json.dumps(asdict(m), indent=2))
    else:
        typer.echo(
            f"{t.name}, {subject} doing {plan}, {mode} robot, prediction {'on' if prediction else 'off'}: "
            f"{'done' if m.finished else 'NOT done'} in {m.completion_time:.1f} s, waited {m.waiting_time:.1f} s, "
            f"{m.deliveries} deliveries, {m.recoveries} recoveries, min distance {100 * m.min_distance:.1f} cm, "
            f"{m.collisions} collisions"
        )
        for d in result.log.decisions:
            typer.echo(f"  {d.t:6.1f} s  {d.execute or 'wait':<5} {d.reason}")
    for path, what in ((mcap, "MCAP log"), (log, "episode log"), (record, "recording")):
        if path is not None:
            err.print(f"wrote {what} {path}", highlight=False)


@app.command("run")
def run_recording(
    recording: Annotated[Path, typer.Argument(help="A recording (.npz or .csv; see workmate.perception.files).")],
    task: Annotated[str, typer.Option(help="A built-in task or a task file.")] = "desktop_assembly",
    scene: Annotated[str, typer.Option(help="A built-in scene or a scene file (the cell's layout).")] = (
        "desktop_cell"
    ),
    model: Annotated[Path | None, typer.Option(help="A motion model file (default: the shipped one).")] = None,
    trajectory_model: Annotated[
        Path | None, typer.Option(help="A trajectory model file (default: the shipped one; needs --radius).")
    ] = None,
    radius: Annotated[
        float | None,
        typer.Option(help="The predictor's 95 % radius (m), at every horizon step (default: the shipped model's)."),
    ] = None,
    prediction: Annotated[bool, typer.Option(help="Trajectory prediction on or off.")] = True,
    threshold: Annotated[float, typer.Option(help="Algorithm 1's threshold.")] = DEFAULT_THRESHOLD,
    latency: Annotated[
        float, typer.Option(help="Seconds from capture to arrival, for a recording without received times.")
    ] = 0.06,
    mcap: Annotated[Path | None, typer.Option(help="Write the run as MCAP (ROS 2 messages, URDF) here.")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the outcome as JSON on stdout.")] = False,
) -> None:
    """Replay a recorded person through the collaborative system against the kinematic robot (no simulated
    person: the recorded one does not react to the robot)."""
    from workmate.perception.files import load_recording
    from workmate.prediction.modelfile import load_trajectory_model
    from workmate.recognition.motion import load_motion_model
    from workmate.replay import replay
    from workmate.scene import load_scene
    from workmate.system import CollaborativeSystem, SystemConfig
    from workmate.task import load_task

    try:
        t = load_task(task)
        cell = load_scene(scene)
        data = load_recording(recording)
        traj = load_trajectory_model(trajectory_model) if trajectory_model else None
        r: Any = None
        if prediction:
            if radius is not None:
                if not (math.isfinite(radius) and radius > 0):
                    raise ConfigError(f"--radius {radius!r}: a finite number of metres > 0 expected")
                r = np.full((traj.horizon if traj is not None else _shipped_horizon()), radius)
            elif traj is not None:
                raise ConfigError("--trajectory-model needs --radius (m), calibrated on people like yours")
            else:
                from workmate.sim.trials import calibrated_radius

                r = calibrated_radius()
        system = CollaborativeSystem(
            t,
            cell,
            SystemConfig(prediction=prediction, threshold=threshold),
            motion_model=load_motion_model(model) if model else None,
            trajectory_model=traj,
            radius=r,
        )
        res = replay(system, data, latency=latency, mcap=mcap)
    except WorkmateError as exc:
        raise _fail(exc) from None
    best = res.log.recognition[-1] if res.log.recognition else None
    summary = {
        "recording": str(recording),
        "frames": res.frames,
        "duration": res.duration,
        "finished": res.finished,
        "deliveries": list(res.deliveries),
        "min_sensed_distance": res.min_distance if math.isfinite(res.min_distance) else None,
        "worker_switches": res.worker_switches,
        "best_plan": None if best is None else t.plans[best.best].name,
        "stream": None if res.stream is None else res.stream.to_dict(),
        "decisions": [
            {"t": d.t, "buffer": list(d.buffer), "execute": d.execute, "recover": d.recover, "reason": d.reason}
            for d in res.log.decisions
        ],
        "events": [{"t": te, "text": e} for te, e in res.log.events],
    }
    if as_json:
        typer.echo(json.dumps(summary, indent=2))
    else:
        typer.echo(
            f"{recording}: {res.frames} frames over {res.duration:.1f} s; robot delivered "
            f"{', '.join(res.deliveries) or 'nothing'}; best plan {summary['best_plan']}; "
            f"min sensed distance {100 * res.min_distance:.1f} cm; {res.worker_switches} worker switches"
        )
        for te, e in res.log.events:
            typer.echo(f"  {te:6.1f} s  {e}")
        if res.stream is not None:
            typer.echo(f"stream: {res.stream.summary()}")
    if mcap is not None:
        err.print(f"wrote MCAP log {mcap}", highlight=False)


def _shipped_horizon() -> int:
    from workmate.prediction.modelfile import default_trajectory_model

    return default_trajectory_model().horizon


@app.command()
def demo(
    out: Annotated[Path, typer.Option(help="Report folder.")] = Path("reports/demo"),
) -> None:
    """The main job: one desktop-assembly episode with the proposed system, against the reactive robot on the
    same worker; writes a timeline, the plan posterior, the distance over time, the MCAP log and a summary."""
    from workmate.demo import run_demo

    try:
        s = run_demo(out)
    except WorkmateError as exc:
        raise _fail(exc) from None
    typer.echo(f"Desktop assembly, subject {s.subject} doing {s.plan} (seed {list(s.seed)}):")
    for name, run in (("proposed", s.proposed), ("reactive", s.reactive)):
        m = run.metrics
        typer.echo(
            f"  {name:<9} done in {m.completion_time:5.1f} s, waited {m.waiting_time:4.1f} s for tools, "
            f"min distance {100 * m.min_distance:.1f} cm, {m.collisions} collisions"
        )
    p = s.proposed.metrics
    typer.echo(
        f"  the proposed system is {100 * s.reduction_vs_reactive:.1f} % faster (paper, over 144 trials: 29.1 %); "
        f"plan recognition {100 * p.pr_accuracy:.1f} %, motion classification {100 * p.mc_accuracy:.1f} %"
    )
    for key, path in s.files.items():
        if path is None:
            err.print(f"  {key}: skipped (install the ros extra: pip install 'workmate[ros]')", highlight=False)
        else:
            typer.echo(f"  {key}: {path}")
    typer.echo(f"  summary: {out / 'summary.json'}")


def main() -> None:
    try:
        app()
    except KeyboardInterrupt:
        err.print("interrupted")
        sys.exit(130)
