"""`maeact collect`, `cache`, `view`, `import-lerobot`, `export-lerobot`: the commands that make or read episodes."""

from __future__ import annotations

import argparse
from pathlib import Path

from maeact.cli.args import at_least, camera_map, comma_list, image_size, shard
from maeact.envs.render import DEFAULT_MULTISAMPLE


# -- collect ---------------------------------------------------------------------------------------------------
def add_collect(sub) -> None:
    p = sub.add_parser("collect", help="scripted demonstrations -> ACT episode files")
    from maeact.envs.tasks import TASKS

    p.add_argument("--task", required=True, help=" | ".join(TASKS))
    p.add_argument("--episodes", type=at_least(1), default=50, help="good episodes to keep (default 50)")
    p.add_argument("--out", type=Path, help="output folder (default data/sim_<task>_scripted)")
    p.add_argument("--image-size", type=image_size, default=(480, 640), help="HxW (default 480x640)")
    p.add_argument("--cameras", type=comma_list, default=["top"], help="comma list (default top)")
    p.add_argument("--workers", type=at_least(1), default=1, help="worker processes (default 1)")
    p.add_argument("--seed", type=at_least(0), default=0, help="episode seeds are seed, seed+1, ... (default 0)")
    p.add_argument("--keep-failed", action="store_true", help="keep episodes whose replay fails")
    p.add_argument("--no-shadows", dest="shadows", action="store_false", help="render without shadows (~3x faster)")
    p.add_argument(
        "--multisample",
        type=at_least(0),
        default=DEFAULT_MULTISAMPLE,
        help=f"samples per pixel (default {DEFAULT_MULTISAMPLE}, the scene's; 0: a 120x160 frame ~2x faster, edges "
        "change; evaluation renders as the data was)",
    )
    p.add_argument(
        "--no-compression",
        dest="compression",
        action="store_const",
        const=None,
        default="gzip",
        help="write uncompressed images (the reference layout; ~370 MB an episode at 480x640)",
    )
    p.add_argument("--max-attempts", type=at_least(1), default=None, help="cap on screened episodes (default 2N+10)")
    p.add_argument(
        "--shard",
        type=shard,
        default=None,
        help="i/n: screen every attempt but record only episodes i, i+n, ... (0-based); the n shards' files "
        "together are the unsharded dataset",
    )
    p.set_defaults(func=_run_collect)


def _run_collect(args: argparse.Namespace) -> None:
    from maeact.data.collect import collect

    out = args.out or Path("data") / f"sim_{args.task}_scripted"
    report = collect(
        args.task,
        args.episodes,
        out,
        image_size=args.image_size,
        cameras=args.cameras,
        workers=args.workers,
        seed=args.seed,
        keep_failed=args.keep_failed,
        shadows=args.shadows,
        multisample=args.multisample,
        compression=args.compression,
        max_attempts=args.max_attempts,
        shard=args.shard,
    )
    print(f"{args.task}: {report.summary()}")


# -- cache ---------------------------------------------------------------------------------------------------
def add_cache(sub) -> None:
    p = sub.add_parser("cache", help="list or remove the memmapped dataset caches (rebuilt on demand)")
    p.add_argument("--root", type=Path, default=Path("data"), help="dataset root (default data; caches in .cache)")
    p.add_argument("--clear", action="store_true", help="remove every cache (training rebuilds what it needs)")
    p.set_defaults(func=_run_cache)


def _run_cache(args: argparse.Namespace) -> None:
    import json
    import shutil

    if args.root.exists() and not args.root.is_dir():
        raise ValueError(f"--root {args.root} is a file, not a folder: give the dataset root (default data), the "
                         "folder holding sim_<task>_scripted folders and their .cache")  # fmt: skip
    folder = args.root / ".cache"
    entries = sorted(p for p in folder.iterdir() if p.is_dir()) if folder.is_dir() else []
    if not entries:
        print(f"no dataset caches in {folder}")
        return
    total = 0
    for entry in entries:
        size = sum(f.stat().st_size for f in entry.rglob("*") if f.is_file())
        total += size
        meta = entry / "done.json"
        if meta.is_file():
            info = json.loads(meta.read_text())
            what = f"tasks {info['tasks']}, cameras {info['cameras'] or 'none'}, chunk {info['chunk_size']}"
        else:
            what = "being built, or an interrupted build"
        print(f"{entry.name}  {size / 2**20:8.1f} MiB  {what}")
        if args.clear:
            shutil.rmtree(entry)
    print(f"{'removed' if args.clear else 'total'}: {len(entries)} caches, {total / 2**20:.1f} MiB in {folder}")


# -- view ----------------------------------------------------------------------------------------------------
def add_view(sub) -> None:
    p = sub.add_parser("view", help="record dataset episodes for the Rerun viewer, or open a run's recording")
    p.add_argument("target", type=Path, help="an episode folder, one episode_<i>.hdf5, or a training run's folder")
    p.add_argument("--out", type=Path, default=None, help=".rrd file (default next to the data)")
    p.add_argument("--episodes", type=at_least(1), default=None, help="first K episodes of a folder (default all)")
    p.add_argument("--cameras", type=comma_list, default=None, help="comma list (default all)")
    p.add_argument("--web", action="store_true", help="a run's recording: in the web viewer (port 9090)")
    p.add_argument("--no-open", action="store_true", help="a run's recording: print the viewer's command only")
    p.set_defaults(func=_run_view)


def _run_view(args: argparse.Namespace) -> None:
    from maeact.folders import RUN_FILES, holds
    from maeact.recording import run_view

    if holds(args.target, RUN_FILES):  # a training run: open its recording (docs/watching.md)
        _open_run_recording(args.target, web=args.web, open_it=not args.no_open)
        return
    path = run_view(args.target, args.out, args.episodes, args.cameras)
    print(f"recording: {path}  (open it with `rerun {path}`)")


def _open_run_recording(run: Path, *, web: bool, open_it: bool) -> None:
    import os

    from maeact.recording.view import run_recording, viewer_command

    path, live = run_recording(run)
    command = viewer_command(live or path, web=web)
    print(f"{'live: ' + live if live else 'recording: ' + str(path)}  ({' '.join(command)})")
    if open_it:
        os.execv(command[0], command)


# -- LeRobot datasets ----------------------------------------------------------------------------------------
def add_import_lerobot(sub) -> None:
    p = sub.add_parser("import-lerobot", help="a local LeRobotDataset folder (v3.0) -> ACT episode files")
    p.add_argument("folder", type=Path, help="LeRobotDataset root (holds meta/info.json)")
    p.add_argument("--task", required=True, help="registry task the episodes demonstrate (sets the evaluation env)")
    p.add_argument("--out", type=Path, help="output folder (default data/sim_<task>_scripted)")
    p.add_argument("--lerobot-task", default=None, help="import only episodes of this task string")
    p.add_argument("--episodes", type=at_least(1), default=None, help="first K episodes (default all)")
    p.add_argument("--state-key", default="observation.state", help="14-D joint positions (default %(default)s)")
    p.add_argument("--action-key", default="action", help="14-D joint targets (default %(default)s)")
    p.add_argument("--velocity-key", default="observation.velocity", help="14-D joint velocities, if present")
    p.add_argument("--env-state-key", default="observation.environment_state", help="object poses, if present")
    p.add_argument(
        "--camera",
        type=camera_map,
        action="append",
        default=[],
        help="NAME=KEY, repeatable (default: every observation.images.<NAME>)",
    )
    p.set_defaults(func=_run_import_lerobot)


def _run_import_lerobot(args: argparse.Namespace) -> None:
    from maeact.data.lerobot import FeatureKeys, import_lerobot

    keys = FeatureKeys(args.state_key, args.action_key, args.velocity_key, args.env_state_key, dict(args.camera))
    out = args.out or Path("data") / f"sim_{args.task}_scripted"
    import_lerobot(args.folder, args.task, out, keys=keys, task_text=args.lerobot_task, episodes=args.episodes)
    print(f"{args.task}: imported into {out}; train with `maeact train recipe=<recipe> data.root={out.parent}`")


def add_export_lerobot(sub) -> None:
    p = sub.add_parser("export-lerobot", help="ACT episode files -> a LeRobotDataset folder (v3.0)")
    p.add_argument("folder", type=Path, help="folder of episode_<i>.hdf5 files")
    p.add_argument("--out", type=Path, required=True, help="new LeRobotDataset root")
    p.add_argument("--task-text", default=None, help="task string of every frame (default the task name)")
    p.add_argument("--episodes", type=at_least(1), default=None, help="first K episodes (default all)")
    p.set_defaults(func=_run_export_lerobot)


def _run_export_lerobot(args: argparse.Namespace) -> None:
    from maeact.data.lerobot import export_lerobot

    out = export_lerobot(args.folder, args.out, task_text=args.task_text, episodes=args.episodes)
    print(f"LeRobotDataset: {out} (open it with LeRobotDataset(repo_id=<any>, root={str(out)!r}))")
