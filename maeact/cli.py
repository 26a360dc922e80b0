"""`maeact` command line: thin parsing on top of the library; errors are one line, never a deep traceback."""

from __future__ import annotations

import argparse
import logging
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from maeact import __version__

log = logging.getLogger("maeact")

# Errors that carry a complete, user-facing one-line message.
USER_ERRORS: tuple[type[BaseException], ...] = (ValueError, FileNotFoundError, RuntimeError, KeyError)


def _image_size(text: str) -> tuple[int, int]:
    try:
        h, w = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"image size must look like 480x640, got {text!r}") from None
    if h <= 0 or w <= 0:
        raise argparse.ArgumentTypeError(f"image size must be positive, got {text!r}")
    return h, w


class _Parser(argparse.ArgumentParser):
    """argparse with the project's one-line errors: ``error: <what>; see `maeact <cmd> --help` ``."""

    def error(self, message: str):  # type: ignore[override]
        print(f"error: {message}; see `{self.prog} --help`", file=sys.stderr)
        raise SystemExit(2)


def _at_least(low: int) -> Callable[[str], int]:
    """An argparse type: an integer >= ``low`` (a count of 0 or -1 is a usage error, not an empty run)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"must be >= {low}, got {value}")
        return value

    parse.__name__ = f"integer >= {low}"
    return parse


def _cameras(text: str) -> list[str]:
    return [c for c in text.split(",") if c]


# -- collect ---------------------------------------------------------------------------------------------------
def _add_collect(sub) -> None:
    p = sub.add_parser("collect", help="scripted demonstrations -> ACT episode files")
    from maeact.envs.tasks import TASKS

    p.add_argument("--task", required=True, help=" | ".join(TASKS))
    p.add_argument("--episodes", type=_at_least(1), default=50, help="good episodes to keep (default 50)")
    p.add_argument("--out", type=Path, help="output folder (default data/sim_<task>_scripted)")
    p.add_argument("--image-size", type=_image_size, default=(480, 640), help="HxW (default 480x640)")
    p.add_argument("--cameras", type=_cameras, default=["top"], help="comma list (default top)")
    p.add_argument("--workers", type=_at_least(1), default=1, help="worker processes (default 1)")
    p.add_argument("--seed", type=_at_least(0), default=0, help="episode seeds are seed, seed+1, ... (default 0)")
    p.add_argument("--keep-failed", action="store_true", help="keep episodes whose replay fails")
    p.add_argument("--no-shadows", dest="shadows", action="store_false", help="render without shadows (~3x faster)")
    p.add_argument(
        "--no-compression",
        dest="compression",
        action="store_const",
        const=None,
        default="gzip",
        help="write uncompressed images (the reference layout; ~370 MB an episode at 480x640)",
    )
    p.add_argument("--max-attempts", type=_at_least(1), default=None, help="cap on screened episodes (default 2N+10)")
    p.add_argument(
        "--shard",
        type=_shard,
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
        compression=args.compression,
        max_attempts=args.max_attempts,
        shard=args.shard,
    )
    print(f"{args.task}: {report.summary()}")


# -- info ----------------------------------------------------------------------------------------------------
def _add_info(sub) -> None:
    p = sub.add_parser("info", help="parameter count by component of a recipe's policy")
    p.add_argument("--recipe", required=True, help="recipe name (see `maeact train --list`) or YAML path")
    p.add_argument("overrides", nargs="*", help="key=value overrides, e.g. model.decoder_layers=7")
    p.set_defaults(func=_run_info)


def _run_info(args: argparse.Namespace) -> None:
    from maeact.config import load_recipe
    from maeact.modules import build_policy
    from maeact.modules.summary import format_parameter_table, parameter_table

    recipe = load_recipe(args.recipe, args.overrides)
    m = recipe.model
    print(
        f"{recipe.name}: {recipe.description}\n"
        f"tasks {recipe.data.tasks}; observation {m.observation} {m.cameras if m.observation == 'images' else ''}; "
        f"D {m.hidden_dim}, FF {m.ff_dim}, enc {m.enc_layers}, cvae {m.cvae_layers}, dec {m.decoder_layers}, "
        f"C {m.chunk_size}; queries {m.queries}, heads {m.heads}, loss.latent {recipe.loss.latent}"
    )
    print(format_parameter_table(parameter_table(build_policy(m))))


# -- train ---------------------------------------------------------------------------------------------------
def _add_train(sub) -> None:
    p = sub.add_parser(
        "train",
        help="train a recipe: maeact train recipe=<name or path> [key=value ...] | --list",
        description="Train a recipe. `maeact train --list` prints the recipes.",
    )
    p.add_argument("args", nargs=argparse.REMAINDER, help="recipe=<name or path> and key=value overrides")
    p.set_defaults(func=_run_train)


TRAIN_USAGE = "usage: maeact train recipe=<name or path> [key=value ...]  |  maeact train --list"


def parse_train_args(argv: Sequence[str]) -> tuple[str | None, list[str], bool]:
    """``["recipe=x", "train.lr=1e-4", ...]`` or ``["--list"]`` -> ``(recipe, overrides, list_recipes)``."""
    from maeact.config import RecipeError

    recipe, overrides, listing = None, [], False
    for arg in argv:
        if arg in ("--list", "-l"):
            listing = True
        elif arg.startswith("recipe="):
            recipe = arg.split("=", 1)[1]
        elif arg.startswith("-"):
            raise RecipeError(f"unknown option {arg!r}; {TRAIN_USAGE}")
        else:
            overrides.append(arg)
    return recipe, overrides, listing


def run_train_cli(argv: Sequence[str]) -> int:
    """``maeact train`` with the arguments after ``train`` (under ``torchrun`` every process runs it)."""
    from maeact.config import RecipeError, format_recipe_list, load_recipe
    from maeact.training import train

    recipe, overrides, listing = parse_train_args(argv)
    if listing:
        print(format_recipe_list())
        return 0
    if recipe is None:
        raise RecipeError(f"no recipe given; {TRAIN_USAGE} (`maeact train --list` shows the recipes)")
    rank = int(os.environ.get("RANK", "0"))
    if rank != 0:
        logging.getLogger("maeact").setLevel(logging.WARNING)  # one voice per job
    out = train(load_recipe(recipe, overrides))
    if rank == 0:
        print(f"run folder: {out}")
    return 0


def _run_train(args: argparse.Namespace) -> None:
    run_train_cli(args.args)


# -- eval ----------------------------------------------------------------------------------------------------
def _add_eval(sub) -> None:
    p = sub.add_parser("eval", help="evaluate a checkpoint with the paper's protocol")
    p.add_argument("--ckpt", required=True, type=Path, help="runs/<run>/best.pt")
    p.add_argument("--tasks", type=_cameras, default=None, help="comma list (default: the recipe's tasks)")
    p.add_argument("--episodes", type=_at_least(1), default=50, help="episodes per task and seed (default 50)")
    p.add_argument("--seeds", type=_at_least(1), default=3, help="evaluation seeds (default 3)")
    p.add_argument(
        "--selection-seeds",
        action="store_true",
        help="use the selection seeds (50000, 150000, ...) that training-time rollouts pick checkpoints on, "
        "instead of the reported evaluation seeds (100000, 200000, ...)",
    )
    p.add_argument(
        "--shard",
        type=_shard,
        default=None,
        help="i/n: run only the i-th of n deterministic slices of the episodes (0-based; combine the n outputs "
        "with `maeact eval-merge`)",
    )
    p.add_argument("--temporal-ensemble", choices=["on", "off", "both"], default="both")
    p.add_argument("--workers", type=_at_least(1), default=1, help="worker processes (results do not depend on it)")
    p.add_argument(
        "--record", type=_at_least(0), default=0, help="record the first K episodes per task to rollouts.rrd"
    )
    p.add_argument("--out", type=Path, default=None, help="output folder (default <ckpt folder>/eval)")
    p.add_argument("--render-size", type=_image_size, default=None, help="HxW (default: as the training data)")
    p.add_argument("--max-steps", type=_at_least(1), default=None, help="episode length (default the task's, 400)")
    p.add_argument(
        "--amp", choices=["auto", "on", "off"], default="auto", help="bf16 at inference (auto: large images)"
    )
    p.add_argument(
        "--channels-last", choices=["auto", "on", "off"], default="auto", help="channels-last (auto: image policies)"
    )
    p.set_defaults(func=_run_eval)


def _switch(value: str) -> bool | str:
    """on/off/auto of a command-line switch as `evaluate` takes it."""
    return {"on": True, "off": False}.get(value, value)


def _run_eval(args: argparse.Namespace) -> None:
    from maeact.evaluation import EVAL_SEED_BASE, SELECTION_SEED_BASE, evaluate, report_markdown

    report = evaluate(
        args.ckpt,
        tasks=args.tasks,
        episodes=args.episodes,
        seeds=args.seeds,
        temporal_ensemble=args.temporal_ensemble,
        workers=args.workers,
        record=args.record,
        out=args.out,
        render_size=args.render_size,
        max_steps=args.max_steps,
        seed_base=SELECTION_SEED_BASE if args.selection_seeds else EVAL_SEED_BASE,
        shard=args.shard,
        amp=_switch(args.amp),
        channels_last=_switch(args.channels_last),
    )
    print(report_markdown(report))
    print(f"results: {report['out']}/eval.json")
    if "recording" in report:
        print(f"recording: {report['recording']}  (open it with `rerun {report['recording']}`)")


def _shard(text: str) -> tuple[int, int]:
    try:
        i, n = (int(v) for v in text.split("/"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected i/n such as 0/4, got {text!r}") from None
    if n < 1 or not 0 <= i < n:
        raise argparse.ArgumentTypeError(f"need 0 <= i < n, got {text!r}")
    return i, n


def _add_eval_merge(sub) -> None:
    p = sub.add_parser("eval-merge", help="combine the eval.json files of `maeact eval --shard i/n` runs")
    p.add_argument("reports", nargs="+", type=Path, help="the shards' eval.json files (or their folders)")
    p.add_argument("--out", type=Path, required=True, help="output folder for the merged eval.json + table.md")
    p.set_defaults(func=_run_eval_merge)


def _run_eval_merge(args: argparse.Namespace) -> None:
    import json

    from maeact.data.atomic import write_json
    from maeact.evaluation import merge_reports, report_markdown

    reports = []
    for path in args.reports:
        path = path / "eval.json" if path.is_dir() else path
        try:
            reports.append(json.loads(path.read_text()))
        except (OSError, ValueError) as e:
            raise ValueError(f"{path}: not a readable eval.json ({e.__class__.__name__})") from None
    merged = merge_reports(reports)
    args.out.mkdir(parents=True, exist_ok=True)
    write_json(args.out / "eval.json", merged)
    table = report_markdown(merged)
    (args.out / "table.md").write_text(table + "\n")
    print(table)
    print(f"results: {args.out}/eval.json ({merged['merged_from']} shards, {len(merged['episodes'])} episodes)")


# -- cache ---------------------------------------------------------------------------------------------------
def _add_cache(sub) -> None:
    p = sub.add_parser("cache", help="list or remove the memmapped dataset caches (rebuilt on demand)")
    p.add_argument("--root", type=Path, default=Path("data"), help="dataset root (default data; caches in .cache)")
    p.add_argument("--clear", action="store_true", help="remove every cache (training rebuilds what it needs)")
    p.set_defaults(func=_run_cache)


def _run_cache(args: argparse.Namespace) -> None:
    import json
    import shutil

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
            what = "incomplete (an interrupted build)"
        print(f"{entry.name}  {size / 2**20:8.1f} MiB  {what}")
        if args.clear:
            shutil.rmtree(entry)
    print(f"{'removed' if args.clear else 'total'}: {len(entries)} caches, {total / 2**20:.1f} MiB in {folder}")


# -- view ----------------------------------------------------------------------------------------------------
def _add_view(sub) -> None:
    p = sub.add_parser("view", help="record dataset episodes for the Rerun viewer")
    p.add_argument("target", type=Path, help="an episode folder or one episode_<i>.hdf5")
    p.add_argument("--out", type=Path, default=None, help=".rrd file (default next to the data)")
    p.add_argument("--episodes", type=_at_least(1), default=None, help="first K episodes of a folder (default all)")
    p.add_argument("--cameras", type=_cameras, default=None, help="comma list (default all)")
    p.set_defaults(func=_run_view)


def _run_view(args: argparse.Namespace) -> None:
    from maeact.recording import run_view

    path = run_view(args.target, args.out, args.episodes, args.cameras)
    print(f"recording: {path}  (open it with `rerun {path}`)")


# -- LeRobot datasets ----------------------------------------------------------------------------------------
def _camera_map(text: str) -> tuple[str, str]:
    name, sep, key = text.partition("=")
    if not sep or not name or not key:
        raise argparse.ArgumentTypeError(f"expected NAME=KEY (e.g. top=observation.images.top), got {text!r}")
    return name, key


def _add_import_lerobot(sub) -> None:
    p = sub.add_parser("import-lerobot", help="a local LeRobotDataset folder (v3.0) -> ACT episode files")
    p.add_argument("folder", type=Path, help="LeRobotDataset root (holds meta/info.json)")
    p.add_argument("--task", required=True, help="registry task the episodes demonstrate (sets the evaluation env)")
    p.add_argument("--out", type=Path, help="output folder (default data/sim_<task>_scripted)")
    p.add_argument("--lerobot-task", default=None, help="import only episodes of this task string")
    p.add_argument("--episodes", type=_at_least(1), default=None, help="first K episodes (default all)")
    p.add_argument("--state-key", default="observation.state", help="14-D joint positions (default %(default)s)")
    p.add_argument("--action-key", default="action", help="14-D joint targets (default %(default)s)")
    p.add_argument("--velocity-key", default="observation.velocity", help="14-D joint velocities, if present")
    p.add_argument("--env-state-key", default="observation.environment_state", help="object poses, if present")
    p.add_argument(
        "--camera",
        type=_camera_map,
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


def _add_export_lerobot(sub) -> None:
    p = sub.add_parser("export-lerobot", help="ACT episode files -> a LeRobotDataset folder (v3.0)")
    p.add_argument("folder", type=Path, help="folder of episode_<i>.hdf5 files")
    p.add_argument("--out", type=Path, required=True, help="new LeRobotDataset root")
    p.add_argument("--task-text", default=None, help="task string of every frame (default the task name)")
    p.add_argument("--episodes", type=_at_least(1), default=None, help="first K episodes (default all)")
    p.set_defaults(func=_run_export_lerobot)


def _run_export_lerobot(args: argparse.Namespace) -> None:
    from maeact.data.lerobot import export_lerobot

    out = export_lerobot(args.folder, args.out, task_text=args.task_text, episodes=args.episodes)
    print(f"LeRobotDataset: {out} (open it with LeRobotDataset(repo_id=<any>, root={str(out)!r}))")


# -- quickstart ------------------------------------------------------------------------------------------------
def _add_quickstart(sub) -> None:
    p = sub.add_parser(
        "quickstart", help="the main job on a small default: collect, train a mini MAE-ACT, evaluate, record"
    )
    p.add_argument("--out", type=Path, default=Path("runs/quickstart"), help="output folder")
    p.add_argument("--episodes", type=_at_least(2), default=30, help="demonstrations per task (default 30)")
    p.add_argument("--eval-episodes", type=_at_least(1), default=10, help="evaluation episodes per task (default 10)")
    p.add_argument("--workers", type=_at_least(1), default=2)
    p.add_argument("--smoke", action="store_true", help="test size: a toy model, a few steps, short episodes")
    p.add_argument("overrides", nargs="*", help="recipe overrides, e.g. train.steps=3000")
    p.set_defaults(func=_run_quickstart)


def _run_quickstart(args: argparse.Namespace) -> None:
    from maeact.quickstart import quickstart

    quickstart(args.out, episodes=args.episodes, eval_episodes=args.eval_episodes, workers=args.workers,
               smoke=args.smoke, overrides=args.overrides)  # fmt: skip


# -- entry point -----------------------------------------------------------------------------------------------
COMMANDS: Sequence[Callable] = (
    _add_collect, _add_info, _add_train, _add_eval, _add_eval_merge, _add_cache, _add_view, _add_import_lerobot,
    _add_export_lerobot, _add_quickstart
)  # fmt: skip


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="maeact", description="Multi-task bimanual imitation learning (MAE-ACT).")
    parser.add_argument("--version", action="version", version=f"maeact {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging and full tracebacks")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for add in COMMANDS:
        add(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["train"]:  # its options (--list) and key=value overrides: parse_train_args
        args = parser.parse_args(["train"])
        args.args = argv[1:]
    else:
        args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    log.setLevel(logging.DEBUG if args.verbose else logging.INFO)
    try:
        args.func(args)
    except USER_ERRORS as e:
        if args.verbose:
            raise
        message = e.args[0] if isinstance(e, KeyError) and e.args else e
        print(f"error: {message}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # e.g. `maeact train --list | head`
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:
        print(
            "interrupted; finished episode files and checkpoints are kept (run again to resume)",
            file=sys.stderr,
        )
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
