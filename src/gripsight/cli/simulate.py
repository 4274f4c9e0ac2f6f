"""``gripsight simulate``: labelled, physically simulated grasps written as a dataset."""

from __future__ import annotations

import argparse
import math
import time
from collections import Counter
from pathlib import Path
from typing import TYPE_CHECKING

from gripsight.cli.common import progress_bar
from gripsight.errors import InputError, SourceError, UsageError

if TYPE_CHECKING:
    from gripsight.synthetic.physics.generate import SimulationParams

#: Where an unfinished dataset says so (``generate.INCOMPLETE_FILE``, named here so that
#: ``--help`` does not import the simulation).
INCOMPLETE_FILE = "INCOMPLETE.json"

__all__ = ["add_simulate_parser"]

_DESCRIPTION = """\
Write OUT, a labelled dataset of simulated grasps, in gripsight's sequence format, to
test and tune on before recording (PyBullet, on the CPU: pip install 'gripsight[simulate]').

Each trial: a parallel two-finger gripper with compliant pads closes on an object with a
force-limited squeeze and lifts it. The objects vary in shape (box, cylinder, a bar
lying down), size, mass, friction and look (generated textures, or a plain colour).
Whether the object slips is the physics' answer to the load: friction at the pads
against the weight and the lift's acceleration. Trials are set up as

  stable     a firm grip; some are shaken gently
  slow-slip  holds the weight but not the lift's acceleration: slides while it speeds up
  drop       too weak a squeeze: falls as the lift starts
  rotate     a bar gripped off its centre: gravity turns it between the pads
  shake      holds when still, slips at the peaks of a hard shake (stick-slip)
  regrasp    the squeeze loosens for a moment, the object slides, and is caught again

with distractors in some: boxes moving behind the grasp, a bar passing in front of the
cameras, the light dimming. The depth images pass through a sensor model: noise growing
with the square of the distance, holes at depth edges, nothing nearer than 0.105 m.

Labels come from the physics: the object's pose in the palm at every frame
(object_pose.csv); slip once it has moved more than 2 mm or turned more than 2 degrees
in the palm after the lift started, with that frame as the onset; held = both fingers
touch it. Trial i is drawn from (--seed, i): the same data on any run, with any
--workers.

--world picks the look: preset (one fixed camera, gripper look and depth model), or
the randomised worlds A and B, drawn per trial: wrist camera mount, tilt and field of
view, finger colour and size, table, walls and plinth, object looks (some transparent),
light dimming and brightening, distractors, and the depth sensor (D435-like in A,
D405-like in B). A and B share the physics and draw disjoint looks: choose defaults on
one, report them on the other (docs/simulate.md lists what differs).

Layout: OUT/wrist/trial-NNNN/ (eye-in-hand, S0's view) and OUT/head/trial-NNNN/
(external, S2's view, with calibration/ gripper images and masks); OUT/gripper.toml,
the wrist camera's finger calibration (preset world; in A and B each wrist trial folder
has its own gripper.toml, as its camera differs); OUT/trials.csv, one row per trial, written once
every trial is. Until then (a run under way, interrupted or failed) OUT/INCOMPLETE.json
lists the trials finished and missing; the same command again finishes the dataset,
keeping the finished trials (--overwrite starts again). A trial folder is under its
final name only when whole.

Cost, on 2 cores: 10 to 11 s a trial at 640x480 with the wrist camera (3.2 s at 320x240;
twice that with --camera both; --workers 2 halves the wall time), and about 55 MB a
640x480 sequence on disk (15 MB at 320x240).

Examples:
  gripsight simulate sim/ --trials 50 --seed 1 --workers 2
  gripsight evaluate sim/wrist --config sim/gripper.toml --optimize accuracy
  gripsight simulate simA/ --world A --trials 200 --seed 1 --workers 2
  gripsight simulate sim_head/ --trials 20 --camera head --size 320x240
  gripsight evaluate sim_head/head --task grasp
"""


def add_simulate_parser(
    commands: argparse._SubParsersAction[argparse.ArgumentParser],
    common: argparse.ArgumentParser,
) -> None:
    """Declare ``gripsight simulate`` on the main parser's sub-commands."""
    from gripsight.synthetic.physics.scenario import TRIAL_KINDS

    parser = commands.add_parser(
        "simulate",
        parents=[common],
        help="write a labelled dataset of physically simulated grasps (PyBullet)",
        description=_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("out", metavar="OUT", type=Path, help="the dataset folder to write")
    parser.add_argument("--trials", type=int, default=10, help="number of trials (default 10)")
    parser.add_argument("--seed", type=int, default=0, help="dataset seed (default 0)")
    parser.add_argument(
        "--size",
        default="640x480",
        metavar="WxH",
        help="image size of both cameras (default 640x480)",
    )
    parser.add_argument(
        "--camera",
        choices=("wrist", "head", "both"),
        default="wrist",
        help="cameras to record (default wrist)",
    )
    parser.add_argument(
        "--workers", type=int, default=1, help="processes to simulate in (default 1)"
    )
    parser.add_argument(
        "--duration-s", type=float, default=3.0, help="length of a trial in seconds (default 3.0)"
    )
    parser.add_argument("--fps", type=float, default=30.0, help="camera frame rate (default 30)")
    parser.add_argument(
        "--kind",
        choices=list(TRIAL_KINDS),
        help="make every trial this kind (default: drawn, about half held)",
    )
    parser.add_argument(
        "--world",
        default="preset",
        metavar="{preset,A,B}",
        help="the look of the trials: preset (one fixed camera, gripper look and depth "
        "model; the default) or the randomised worlds A and B, which share the physics "
        "and draw disjoint looks (docs/simulate.md): choose on one, report on the other",
    )
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="write into a folder that has files, replacing its trials",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar on stderr")
    parser.set_defaults(handler=_cmd_simulate)


def _parse_size(text: str) -> tuple[int, int]:
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise UsageError(f"--size: expected WIDTHxHEIGHT such as 640x480, got {text!r}") from None
    return width, height


#: The library's names of what the options set.
_FLAGS = {"size": "--size", "duration_s": "--duration-s", "fps": "--fps"}


def _check_options(args: argparse.Namespace) -> SimulationParams:
    """The simulation the options ask for; ``UsageError`` for an option that makes no
    sense or an output folder that has files, before anything is simulated or written."""
    from gripsight.synthetic.physics.generate import (
        SimulationParams,
        dataset_settings,
        read_unfinished,
    )
    from gripsight.synthetic.physics.scenario import draw_trial

    for flag, value, least in (
        ("--trials", args.trials, 1),
        ("--workers", args.workers, 1),
        ("--seed", args.seed, 0),
    ):
        if value < least:
            raise UsageError(f"{flag}: expected {least} or more, got {value}")
    if not args.fps > 0:
        raise UsageError(f"--fps: expected a number > 0, got {args.fps}")
    for flag, value in (("--fps", args.fps), ("--duration-s", args.duration_s)):
        if not math.isfinite(value):
            raise UsageError(f"{flag}: expected a finite number, got {value}")
    from gripsight.synthetic.physics.scenario import WORLD_NAMES

    if args.world not in WORLD_NAMES:
        raise UsageError(f"--world: expected one of {', '.join(WORLD_NAMES)}, got {args.world!r}")
    width, height = _parse_size(args.size)
    cameras = ("wrist", "head") if args.camera == "both" else (args.camera,)
    try:
        params = SimulationParams(
            width=width,
            height=height,
            cameras=cameras,  # type: ignore[arg-type]
            duration_s=args.duration_s,
            fps=args.fps,
            world=args.world,
        )
        # The trial limits (a trial must be long enough to close, lift and hold).
        draw_trial(args.seed, 0, kind=args.kind, duration_s=params.duration_s, fps=params.fps)
    except InputError as err:
        name, _, problem = str(err).partition(": ")
        raise UsageError(f"{_FLAGS[name]}: {problem}" if name in _FLAGS else str(err)) from None
    out: Path = args.out
    if out.exists() and not out.is_dir():
        raise UsageError(f"{out}: expected a folder for the dataset, got a file")
    try:
        has_files = out.is_dir() and any(out.iterdir())
    except OSError as err:
        raise SourceError(f"{out}: cannot list folder: {err.strerror or err}") from err
    if has_files and not args.overwrite:
        unfinished = read_unfinished(out)
        if unfinished is None:
            raise UsageError(
                f"{out}: expected an empty or missing folder, got one with files "
                "(pass --overwrite to write into it)"
            )
        settings = dataset_settings(args.trials, seed=args.seed, params=params, kind=args.kind)
        if unfinished["settings"] != settings:
            raise UsageError(
                f"{out}: an unfinished dataset of other settings; finish it with "
                f"`{_command(out, unfinished['settings'])}`, or pass --overwrite to start again"
            )
    return params


def _command(out: Path, settings: object) -> str:
    """The ``gripsight simulate`` command line that makes a dataset of ``settings`` (as
    :func:`~gripsight.synthetic.physics.generate.dataset_settings` gives them)."""
    try:
        assert isinstance(settings, dict)
        sim = settings["simulation"]
        cameras = sim["cameras"]
        words = [
            "gripsight simulate", str(out),
            "--trials", str(settings["trials"]), "--seed", str(settings["seed"]),
            "--size", f"{sim['width']}x{sim['height']}",
            "--camera", "both" if len(cameras) == 2 else str(cameras[0]),
            "--duration-s", f"{sim['duration_s']:g}", "--fps", f"{sim['fps']:g}",
        ]  # fmt: skip
        if settings["kind"] is not None:
            words += ["--kind", str(settings["kind"])]
        if sim.get("world", "preset") != "preset":
            words += ["--world", str(sim["world"])]
    except (AssertionError, KeyError, TypeError, IndexError, ValueError):
        return f"gripsight simulate {out} with the settings in {out / INCOMPLETE_FILE}"
    return " ".join(words)


def _cmd_simulate(args: argparse.Namespace) -> int:
    from gripsight.synthetic.physics.generate import (
        TrialResult,
        dataset_settings,
        simulate_dataset,
    )

    params = _check_options(args)
    settings = dataset_settings(args.trials, seed=args.seed, params=params, kind=args.kind)
    cameras = params.cameras
    started = time.perf_counter()
    done: list[TrialResult] = []
    frames_per_trial = round(params.duration_s * params.fps)
    total = args.trials * frames_per_trial
    # One step a frame in one process; a trial's frames at once from worker processes.
    with progress_bar(total, "frames", enabled=not args.quiet) as update:
        progressed = [0]

        def on_frame(_: int) -> None:
            progressed[0] += 1
            update(progressed[0], total)

        def on_trial(result: TrialResult) -> None:
            done.append(result)
            progressed[0] = len(done) * frames_per_trial
            update(progressed[0], total)

        try:
            results = simulate_dataset(
                args.out,
                args.trials,
                seed=args.seed,
                params=params,
                kind=args.kind,
                workers=args.workers,
                overwrite=args.overwrite,
                resume=not args.overwrite,
                on_trial=on_trial,
                on_frame=on_frame,
            )
        except BaseException as err:
            if (args.out / INCOMPLETE_FILE).is_file():
                err.add_note(f"to finish it, run again: {_command(args.out, settings)}")
            raise
    elapsed = time.perf_counter() - started
    slips = sum(r.slip for r in results)
    held = sum(r.held_at_end for r in results)
    timed = [r.seconds for r in results if math.isfinite(r.seconds)]
    per_trial = sum(timed) / max(len(timed), 1)
    lines = [
        f"dataset           {args.out}",
        f"trials            {len(results)} (seed {args.seed}), {params.width}x{params.height} "
        f"at {params.fps:g} fps, {results[0].frames} frames each, camera {args.camera}, "
        f"world {params.world}",
        f"labels            {slips} slip, {len(results) - slips} no slip; "
        f"{held} held at the end, {len(results) - held} dropped",
        f"time              {elapsed:.1f} s in all, {per_trial:.1f} s per trial in one process"
        f" ({args.workers} worker{'s' if args.workers > 1 else ''})",
        "by kind           kind: trials, slip",
    ]
    kinds = Counter(r.kind for r in results)
    for kind, count in sorted(kinds.items()):
        slipped = sum(r.slip for r in results if r.kind == kind)
        lines.append(f"  {kind:<15} {count:>3}, {slipped:>3}")
    lines.append(f"per trial         {args.out / 'trials.csv'}")
    if "wrist" in cameras and params.world != "preset":
        lines.append(
            f"calibration       each trial's own: {args.out / 'wrist'}/TRIAL/gripper.toml "
            f"(world {params.world}: the camera differs per trial)"
        )
    elif "wrist" in cameras:
        lines.append(
            f"try               gripsight evaluate {args.out / 'wrist'} "
            f"--config {args.out / 'gripper.toml'}"
        )
    if "head" in cameras:
        lines.append(f"try               gripsight evaluate {args.out / 'head'} --task grasp")
    print("\n".join(lines))
    return 0
