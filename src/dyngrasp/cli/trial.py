"""``dyngrasp run`` (one trial, its result printed, optionally recorded for ``dyngrasp
view``) and ``dyngrasp demo`` (one UR5 trial with a video, a GIF and a summary); both can
show the trial live in PyBullet's window (``--gui``).

A trial's task is task ``--task-index`` of ``--task-file``, or task ``--task-index`` of
those :func:`dyngrasp.motions.sample_task` draws with ``--seed`` (only that one task is
sampled); the trial's options are ``--method`` and the flags of
:data:`dyngrasp.options.OPTIONS`.
"""

from __future__ import annotations

import json
from pathlib import Path

from dyngrasp.cli.common import (
    MAX_COUNT,
    add_json,
    add_trial_options,
    add_wall_limit,
    check_out_dir,
    check_readable,
    check_writable,
    index,
    method_needs,
    missing_artifacts,
    option_values,
    print_result,
    seed,
    unsimulable,
)
from dyngrasp.errors import DyngraspError

#: The flags that select a sampled task, with their defaults; with ``--task-file`` the
#: file's line names them, and a flag given that says otherwise is refused.
SELECTORS = {"robot": "ur5", "scenario": "linear", "object": "mustard_bottle"}


def task_from_args(a):
    """The task the flags name: line ``--task-index`` of ``--task-file``, or else the
    sampled task ``--task-index`` of ``--robot``, ``--scenario``, ``--object`` with
    ``--seed``, ``--speed-scale`` and ``--task-layout`` (or their ``--protocol``'s)."""
    from dyngrasp.motions import read_tasks, sample_task

    if getattr(a, "task_file", None):
        check_readable(a.task_file, "--task-file", "task file")
        tasks = read_tasks(a.task_file)
        if not tasks:
            raise DyngraspError(
                f"task file {a.task_file} has no tasks: write some with `dyngrasp tasks`"
            )
        if not a.task_index < len(tasks):
            raise DyngraspError(
                f"--task-index {a.task_index} out of range: {a.task_file} has {len(tasks)} tasks"
            )
        task = tasks[a.task_index]
        for name in SELECTORS:
            given = getattr(a, name)
            if given is not None and given != getattr(task, name):
                raise DyngraspError(
                    f"--{name} {given} conflicts with --task-file {a.task_file}: its line "
                    f"{a.task_index + 1} (--task-index {a.task_index}) is {name} "
                    f"{getattr(task, name)} (drop --{name})"
                )
        return task
    values = option_values(a)
    return sample_task(
        *(SELECTORS[k] if getattr(a, k) is None else getattr(a, k) for k in SELECTORS),
        a.task_index,
        a.seed,
        values["speed_scale"],
        values["task_layout"],
    )


def check_artifacts(task, method: str, motion_model: str) -> None:
    """DyngraspError if trials cannot run ``task``'s robot (:func:`unsimulable`) or
    it lacks a shipped artifact ``method`` loads for its object (the motion-aware model
    of ``motion_model``'s protocol; saying what to build), before the trial starts."""
    missing = unsimulable(task.robot) + missing_artifacts(
        task.robot, method_needs(method), [task.object], motion_model
    )
    if missing:
        raise DyngraspError(f"{task.robot} lacks what this trial loads: {'; '.join(missing)}")


def trial_options(a, video: str | None):
    """The :class:`~dyngrasp.options.TrialOptions` of the flags, writing ``video``."""
    from dyngrasp.options import TrialOptions, trial_values

    return TrialOptions(method=a.method, video=video, **trial_values(option_values(a)))


def check_gui(a) -> None:
    """DyngraspError, before any work, where ``--gui`` is given and no display exists."""
    if a.gui:
        from dyngrasp.sim.gui import NO_DISPLAY_FIX, display_problem

        problem = display_problem()
        if problem is not None:
            raise DyngraspError(f"--gui: {problem}: {NO_DISPLAY_FIX}")


def observers(a) -> list:
    """The trial observers the flags ask for: the live window's (``--gui``)."""
    if not a.gui:
        return []
    from dyngrasp.sim.gui import LiveView

    return [LiveView()]


def window_output(a):
    """With ``--gui``, a context in which PyBullet's chatter goes to stderr."""
    import contextlib

    if not a.gui:
        return contextlib.nullcontext()
    from dyngrasp.bullet import stdout_to_stderr

    return stdout_to_stderr()


def cmd_run(a) -> None:
    """Run one trial and print its result row; with ``--record``, write its recording."""
    from dyngrasp.pipeline.trial import run_trial

    if a.video:
        check_writable(a.video, "--video")
    if a.record:
        check_writable(a.record, "--record")
    check_gui(a)
    from dyngrasp.options import id_options

    task = task_from_args(a)
    check_artifacts(task, a.method, option_values(a)["motion_model"])
    watch = observers(a)
    recorder = None
    if a.record:
        from dyngrasp.sim.recording import TrialRecorder

        recorder = TrialRecorder()
        watch.append(recorder)
    opts = trial_options(a, a.video)
    with window_output(a):
        trial = run_trial(task, opts, wall_limit_s=a.wall_limit_s, observers=watch, gui=a.gui)
    result = trial.to_dict()
    result["options"] = id_options(option_values(a))
    if recorder is not None:
        from dyngrasp.sim.recording import save_recording

        rec = recorder.recording(task.to_dict(), a.method, result["options"], result)
        save_recording(a.record, rec)
    print_result(result, a.json, json.dumps(result, indent=2))


def cmd_demo(a) -> None:
    """One UR5 linear trial: ``demo.mp4`` and ``demo.json`` in ``--out``, a summary printed."""
    from dyngrasp.pipeline.trial import run_trial, write_result

    check_out_dir(a.out)
    if a.gif:
        check_writable(a.gif, "--gif")
    check_gui(a)
    task = task_from_args(a)
    check_artifacts(task, a.method, option_values(a)["motion_model"])
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    video = out / "demo.mp4"
    with window_output(a):
        result = run_trial(task, trial_options(a, str(video)), observers=observers(a), gui=a.gui)
    write_result(out / "demo.json", result)
    if a.gif:
        from dyngrasp.sim.video import mp4_to_gif

        mp4_to_gif(video, a.gif)
    summary = {
        "protocol": option_values(a)["protocol"],
        "success": result.success,
        "failure_reason": result.failure_reason,
        "grasp_time_s": result.grasp_time_s,
        "video": str(video),
        "result": str(out / "demo.json"),
        "gif": a.gif,
    }
    print_result(summary, a.json, "\n".join(f"{k}: {v}" for k, v in summary.items()))


def _add_task_flags(p, sampled_only: bool) -> None:
    p.add_argument(
        "--task-index",
        type=index,
        default=0,
        help=f"which task: 0-based, below {MAX_COUNT:,}; default 0"
        + ("" if sampled_only else " (a line of --task-file, or a sampled task)"),
    )
    p.add_argument("--seed", type=seed, default=0, help="the task sampling seed; default 0")


def _add_gui(p) -> None:
    p.add_argument(
        "--gui",
        action="store_true",
        help="show the trial in PyBullet's window in real time, with the controller's "
        "overlays as debug lines (needs a display)",
    )


def register(sub, robots: str) -> None:
    """Add ``run`` and ``demo`` to the subcommands ``sub``."""
    u = sub.add_parser("run", help="run one trial and print its result")
    u.add_argument("--robot", help=f"one of {robots}; default {SELECTORS['robot']}")
    u.add_argument("--object", help=f"an object; default {SELECTORS['object']}")
    u.add_argument("--scenario", help=f"a scenario; default {SELECTORS['scenario']}")
    _add_task_flags(u, sampled_only=False)
    u.add_argument("--task-file", help="take the task from this file instead of sampling it")
    u.add_argument("--video", help="write the trial's video (mp4) here")
    u.add_argument(
        "--record",
        metavar="FILE",
        help="write the trial's recording here (for `dyngrasp view FILE`; e.g. t.dgrec.npz)",
    )
    _add_gui(u)
    add_wall_limit(u, "the trial stops as failure_reason wall_limit")
    add_trial_options(u)
    add_json(u)
    u.set_defaults(fn=cmd_run)

    d = sub.add_parser("demo", help="one UR5 linear trial with a video and a summary")
    d.add_argument("--object", default="mustard_bottle", help="default mustard_bottle")
    _add_task_flags(d, sampled_only=True)
    d.add_argument("--out", default="out/demo", help="directory of demo.mp4 and demo.json")
    d.add_argument("--gif", help="also write a small GIF of the video here")
    _add_gui(d)
    add_trial_options(d)
    add_json(d)
    d.set_defaults(fn=cmd_demo, robot="ur5", scenario="linear")
