"""The harness every diagnostic plugs into: what it reads, the closed-loop episode loop, the outputs it writes.

A diagnostic is a :class:`Diagnostic`: the inputs it reads (checkpoints, ``maeact eval`` reports or a recording),
the options it adds, ``run`` (its inputs -> one JSON document) and ``markdown`` (that document -> its table).
Every diagnostic then shares one command and one output layout: the table on stdout, and with ``--out x.json``
the document in ``x.json`` and the table in ``x.md`` beside it; ``--report x.json`` reprints a saved table.

Closed-loop diagnostics measure the simulation inside evaluation episodes: :func:`closed_loop` plays checkpoints x
tasks x the first reported episodes through ``maeact eval``'s own planning and lockstep groups (G of them a policy
call, ``--group``) and hands every step of each to a :class:`StepProbe`, so what they measure is what an
``eval.json`` of the same G reports, episode for episode.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, Protocol

from maeact.data.atomic import write_atomic

if TYPE_CHECKING:
    from tensordict import TensorDictBase

Reads = Literal["checkpoint", "eval report", "recording"]

INPUT_FLAGS: dict[str, str] = {"checkpoint": "--ckpt", "eval report": "--eval-json", "recording": "--recording"}
"""The option that names a diagnostic's inputs, by what it reads."""

MISSING_FIX: dict[str, str] = {
    "checkpoint": "pass a last.pt/best.pt written by `maeact train`",
    "eval report": "pass an eval.json of `maeact eval`",
    "recording": "make one: `maeact eval --record K`",
}


@dataclass(frozen=True)
class Diagnostic:
    """One diagnostic: what it reads and takes, how it measures (``run``) and how its table reads (``markdown``).

    ``run(args)`` gets the parsed command line: ``args.inputs`` (existing paths), ``args.tasks`` (a list or None)
    and ``args.episodes`` where the diagnostic takes them, and its own ``options``. ``markdown(document, args)``
    is a function of the saved document (and the options), so a saved result's table can be reprinted."""

    name: str
    run: Callable[[argparse.Namespace], dict]
    markdown: Callable[[dict, argparse.Namespace], str]
    help: str
    reads: Reads = "checkpoint"
    single: bool = False
    """Exactly one input (its document describes one checkpoint or recording)."""
    episodes: int | None = None
    """Default of ``--episodes`` (None: the diagnostic takes no episode count)."""
    tasks: bool = False
    """Takes ``--tasks``."""
    default_tasks: tuple[str, ...] = ()
    """``--tasks`` when not given (empty: each checkpoint's own tasks)."""
    options: Callable[[argparse.ArgumentParser], None] | None = None
    indent: int | None = 1
    """JSON indent of the document (each diagnostic's files read as they always did)."""


def checked_inputs(diagnostic: Diagnostic, paths: Sequence[Path]) -> list[Path]:
    """``paths`` if they are files and as many as the diagnostic takes; else a one-line error naming the fix."""
    flag = INPUT_FLAGS[diagnostic.reads]
    if not paths:
        raise ValueError(f"{diagnostic.name} needs {flag} (or --report of a saved result)")
    if diagnostic.single and len(paths) != 1:
        raise ValueError(f"{diagnostic.name} reads one {diagnostic.reads}, got {len(paths)}: pass one {flag}")
    for path in paths:
        if not Path(path).is_file():
            problem = "is a folder, not a file" if Path(path).is_dir() else "does not exist"
            raise FileNotFoundError(f"{diagnostic.reads} {path} {problem}; {MISSING_FIX[diagnostic.reads]}")
    return [Path(p) for p in paths]


def checkpoint_tasks(ckpt: Path, tasks: Sequence[str] | None) -> list[str]:
    """``tasks`` (default: every task ``ckpt`` was trained on), refused by name if it was not trained on one."""
    from maeact.checkpoint import read_checkpoint

    trained = list(read_checkpoint(ckpt)["recipe"]["data"]["tasks"])
    unknown = [t for t in tasks or () if t not in trained]
    if unknown:
        raise ValueError(f"{ckpt} was not trained on {', '.join(unknown)}; its tasks are {', '.join(trained)}")
    return list(tasks) if tasks else trained


def execute(diagnostic: Diagnostic, args: argparse.Namespace) -> str:
    """Run the diagnostic (or reread ``args.report``), write its outputs and return its table."""
    if args.report:
        return "\n\n".join(reprint(diagnostic, path, args) for path in args.report)
    if args.out is not None and args.out.suffix != ".json":
        raise ValueError(f"--out names the JSON file (e.g. {args.out.with_suffix('.json')}); its table goes beside")
    args.inputs = checked_inputs(diagnostic, args.inputs or [])
    import torch

    torch.set_num_threads(1)  # batch-1 networks gain nothing from more threads (and the results are eval's)
    document = diagnostic.run(args)
    table = diagnostic.markdown(document, args)
    if args.out is not None:
        write_outputs(args.out, document, table, diagnostic.indent)
    return table


def write_outputs(out: Path, document: dict, table: str, indent: int | None) -> None:
    """``out`` (the JSON document) and the table beside it (``out`` with suffix ``.md``), each written atomically."""
    write_atomic(out, lambda p: p.write_text(json.dumps(document, indent=indent) + "\n"))
    write_atomic(out.with_suffix(".md"), lambda p: p.write_text(table + "\n"))


def reprint(diagnostic: Diagnostic, path: Path, args: argparse.Namespace) -> str:
    """The table of a document ``--out`` saved; a one-line error when it is another diagnostic's."""
    document = read_document(path)
    try:
        return diagnostic.markdown(document, args)
    except (KeyError, TypeError, IndexError, AttributeError):
        raise ValueError(f"{path} is not a saved {diagnostic.name} result (another diagnostic's?)") from None


def read_document(path: Path) -> dict:
    """A document saved by ``--out``; a one-line error when it is not one."""
    try:
        return json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise FileNotFoundError(f"{path} does not exist; pass a JSON file written by --out") from None
    except (OSError, ValueError) as e:
        raise ValueError(f"{path}: not a readable JSON file ({e.__class__.__name__}); pass one of --out") from None


# -- closed loop ---------------------------------------------------------------------------------------------
class StepProbe(Protocol):
    """Measures one episode: ``step`` sees the env and the step's tensordict after every step, ``record`` gives
    what the episode's JSON holds beyond its number, stage and success."""

    def step(self, env: Any, td: TensorDictBase) -> None: ...

    def record(self) -> dict: ...


class ProbedEnv:
    """An evaluation env that hands each step's tensordict to the probe of the episode it plays (and is that env
    in every other respect)."""

    def __init__(self, env: Any, probes: list[StepProbe], slot: int) -> None:
        self.env, self.probes, self.slot = env, probes, slot

    def step(self, td: TensorDictBase) -> TensorDictBase:
        td = self.env.step(td)
        self.probes[self.slot].step(self.env, td)
        return td

    def __getattr__(self, name: str) -> Any:
        return getattr(self.env, name)


def probed_worker():
    """A `maeact.evaluation.rollout.RolloutWorker` whose envs are :class:`ProbedEnv`: the k-th env of a lockstep
    group feeds ``worker.probes[k]``, so a group is measured as `maeact eval` plays it (its own code path)."""
    from maeact.evaluation.rollout import RolloutWorker

    class ProbedWorker(RolloutWorker):
        def __init__(self) -> None:
            super().__init__()
            self.probes: list[StepProbe] = []

        def env(self, *settings: Any, slot: int = 0) -> ProbedEnv:
            return ProbedEnv(super().env(*settings, slot=slot), self.probes, slot)

    return ProbedWorker()


def play_probed(ckpt: Path, protocol: Any, probe: Callable[[str], StepProbe], progress: str = "") -> list[dict]:
    """Every episode of ``protocol`` (an `maeact.evaluation.EvalProtocol`) on ``ckpt``, in report order, played as
    `maeact eval` plays them (planned into lockstep groups of the protocol's G, one batched policy call per step),
    each measured by a fresh ``probe(task)``: ``{"episode", "stage", "success", **probe.record()}`` per episode.
    An episode's trajectory depends on G alone, so these are the episodes of any report of that protocol at G."""
    import torch
    from tqdm import tqdm

    from maeact.evaluation.driver import load_checked
    from maeact.evaluation.lockstep import play_group
    from maeact.evaluation.plan import plan_groups, plan_jobs

    _, recipe, processor = load_checked(str(ckpt))
    protocol = protocol.resolved(recipe)
    groups = plan_groups(plan_jobs(str(ckpt), protocol, processor), protocol.group)
    worker, episodes = probed_worker(), []
    for group in tqdm(groups, desc=progress or str(ckpt), unit="group", file=sys.stderr):
        worker.probes[:] = [probe(job.task) for job in group.jobs]
        with torch.no_grad():
            results = play_group(group, worker)
        episodes += [{"episode": r.episode, "stage": r.max_reward, "success": r.success, **measure.record()}
                     for r, measure in zip(results, worker.probes, strict=True)]  # fmt: skip
    return episodes


def closed_loop_protocol(args: argparse.Namespace, tasks: Sequence[str]):
    """The protocol a closed-loop diagnostic plays: ``tasks`` x the first ``args.episodes`` episodes of the first
    REPORTED seed group (100000 + i), with temporal ensemble unless ``args.no_te``, in lockstep groups of
    ``args.group`` (`maeact eval`'s defaults otherwise: the first rows of such a report, in that mode)."""
    from maeact.evaluation import EvalProtocol

    mode = "off" if args.no_te else "on"
    return EvalProtocol(tasks=tuple(tasks), episodes=args.episodes, seeds=1, temporal_ensemble=mode, group=args.group)


def closed_loop(
    args: argparse.Namespace,
    probe: Callable[[str], StepProbe],
    summary: Callable[[list[dict]], dict],
    tasks: Sequence[str] | None = None,
) -> dict[str, dict[str, dict]]:
    """checkpoint -> task -> ``{"summary", "episodes"}`` of :func:`closed_loop_protocol`'s episodes, each measured
    by a fresh ``probe(task)`` (:func:`play_probed`). ``tasks`` (default ``args.tasks``, else every task of the
    checkpoint) must be tasks the checkpoint was trained on."""
    results = {}
    for ckpt in args.inputs:
        name = f"{ckpt} (no TE)" if args.no_te else str(ckpt)
        results[name] = {}
        for task in checkpoint_tasks(ckpt, tasks or args.tasks):
            episodes = play_probed(ckpt, closed_loop_protocol(args, [task]), probe, f"{ckpt} {task}")
            results[name][task] = {"summary": summary(episodes), "episodes": episodes}
    return results


def closed_loop_options(parser: argparse.ArgumentParser) -> None:
    """The closed-loop diagnostics' protocol options: the mode (results are named ``<ckpt> (no TE)`` without the
    ensemble) and the lockstep group G."""
    from maeact.evaluation.protocol import DEFAULT_GROUP

    parser.add_argument("--no-te", action="store_true", help="without temporal ensemble (chunks played whole)")
    parser.add_argument("--group", type=int, default=DEFAULT_GROUP, help="G, episodes played in lockstep (default "
                        f"{DEFAULT_GROUP}, maeact eval's; a report's G plays its episodes; 1: batch 1)")  # fmt: skip
