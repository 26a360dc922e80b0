"""torch.compile of the training step: does it compile, how fast is it against eager, does it learn the same?

    .venv/bin/python -m bench.compile [--cases 0 1] [--steps 10] [--curve-steps 200] [--how modules loss] [--fp32]

Per case (the recipe's policy and loss, a synthetic batch of the training batch's keys and shapes, the trainer's
fused AdamW, ``train.deterministic`` and the precision ``train.amp/channels_last=auto`` choose on this CPU, or
fp32 with ``--fp32``), one run side by side, their timed steps interleaved: the eager step and the same step
compiled two ways: ``modules`` is what ``train.compile=true`` does (each `TensorDictModule`'s network compiled,
the TensorDict plumbing eager), ``loss`` compiles the whole loss module (policy included) as one callable. It
prints ms per step (median; the first two calls, compilation included, apart), the graph breaks dynamo
counted (``torch._dynamo.utils.counters``) and, over ``--curve-steps`` steps from the same weights on the same
batches, the eager and compiled loss curves' largest relative gap and each curve's first loss and mean of its
last 20 (the CVAE's noise and dropout are drawn by inductor's generator under compile, so the curves are two
draws, not one). A failure prints its error's last lines.
Run it alone, one torch thread (the default here): the cores are what is measured.
"""

from __future__ import annotations

import argparse
import statistics
import time
import traceback
from collections.abc import Callable

import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule

import maeact  # noqa: F401  (before tensordict/dm_control: preloads triton ahead of EGL)
from maeact.config import RecipeConfig, load_recipe
from maeact.losses.compose import build_loss
from maeact.modules import build_policy
from maeact.precision import images_channels_last, resolve_training_precision
from maeact.training.seeding import set_determinism
from maeact.training.stepper import build_optimizer

CASES = (  # name, recipe, overrides, image H x W
    ("state-only MAE-ACT U+K+H D 256, 2 tasks, batch 8 a task", "mini/mae_act_ukh", ("train.batch_size=8",), None),
    ("images 120x160 ACT D 256, 1 task, batch 8", "mini/act_separate_transfer_cube_images",
     ("model.hidden_dim=256", "model.ff_dim=1024", "data.image_size=[120,160]", "train.batch_size=8"), (120, 160)),
)  # fmt: skip


def batch_of(recipe: RecipeConfig, hw: tuple[int, int] | None, seed: int) -> TensorDict:
    """A synthetic training batch (the keys and shapes `PolicyProcessor.training_batch` serves)."""
    g = torch.Generator().manual_seed(seed)
    m, n = recipe.model, recipe.train.batch_size * recipe.model.num_tasks
    obs: dict = {"qpos": torch.randn(n, m.qpos_dim, generator=g)}
    if hw is not None:
        obs["images"] = {c: torch.randint(0, 256, (n, 3, *hw), dtype=torch.uint8, generator=g) for c in m.cameras}
    else:
        obs["env_state"] = torch.randn(n, m.env_state_dim, generator=g)
        obs["env_state_start"] = obs["env_state"].clone()
    return TensorDict({"observation": obs, "action": torch.randn(n, m.chunk_size, m.action_dim, generator=g),
                       "action_is_pad": torch.zeros(n, m.chunk_size, dtype=torch.bool),
                       "task_id": torch.arange(n) % m.num_tasks}, batch_size=[n])  # fmt: skip


def trainer_step(recipe: RecipeConfig, how: str, amp: bool, channels_last: bool) -> Callable[[TensorDict], float]:
    """One optimiser step of the recipe's policy and loss (eager, or compiled ``how``) in the given precision, as
    `maeact.training.stepper.TrainStepper` runs it; returns the loss."""
    torch.manual_seed(0)
    policy = build_policy(recipe.model).train()
    if channels_last:
        policy = policy.to(memory_format=torch.channels_last)
    if how == "modules":  # train.compile=true: maeact.training.loop._build_policy
        for module in policy.modules():
            if isinstance(module, TensorDictModule):
                module.module.compile()
    loss = build_loss(recipe.loss, policy, num_tasks=recipe.model.num_tasks)
    optimizer = build_optimizer(policy, recipe.train, torch.device("cpu"))
    forward = torch.compile(loss) if how == "loss" else loss

    def step(batch: TensorDict) -> float:
        batch = images_channels_last(batch.clone()) if channels_last else batch
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=amp):
            out = forward(batch)
        total = sum(v for k, v in out.items() if k.startswith("loss"))
        optimizer.zero_grad(set_to_none=True)
        total.backward()
        optimizer.step()
        return float(total.detach())

    return step


def run_case(name: str, recipe: RecipeConfig, hw, args: argparse.Namespace) -> None:
    """Eager and each compiled variant built side by side, their timed steps interleaved (so a change of load
    hits all alike), then their loss curves from the same weights on the same batches."""
    if not args.fp32:
        resolve_training_precision(recipe, torch.device("cpu"))  # what train.amp/channels_last=auto run here
    amp, cl = (False, False) if args.fp32 else (bool(recipe.train.amp), bool(recipe.train.channels_last))
    label = f"{name}, {'bf16' if amp else 'fp32'}{' + channels-last' if cl else ''}"
    batches = [batch_of(recipe, hw, seed) for seed in range(4)]
    steps, first_s, graphs, breaks, failed = {}, {}, {}, {}, set()
    for how in ("eager", *args.how):
        torch._dynamo.utils.counters.clear()
        try:
            steps[how] = trainer_step(recipe, how, amp, cl)
            t0 = time.perf_counter()
            for i in range(2):  # compiles (and recompiles once, if dynamo then marks a size dynamic)
                steps[how](batches[i])
            first_s[how] = time.perf_counter() - t0
        except Exception as e:  # the outcome is the measurement
            lines = [ln for ln in traceback.format_exception(e) if ln.strip()]
            print(f"| {label} | {how} | FAILED: {type(e).__name__}: {str(e).splitlines()[0][:200]} |")
            print("    " + "    ".join(lines[-6:]).rstrip())
            failed.add(how)
            steps.pop(how, None)
            continue
        breaks[how] = dict(torch._dynamo.utils.counters["graph_break"])
        graphs[how] = torch._dynamo.utils.counters["stats"].get("unique_graphs", 0)
    times: dict[str, list[float]] = {how: [] for how in steps}
    for i in range(args.steps):
        for how, step in steps.items():
            t0 = time.perf_counter()
            step(batches[i % len(batches)])
            times[how].append(time.perf_counter() - t0)
    fresh = {how: trainer_step(recipe, how, amp, cl) for how in steps}  # the curves from the same initial weights
    curves: dict[str, list[float]] = {how: [] for how in steps}
    for i in range(args.curve_steps):
        for how, step in fresh.items():
            curves[how].append(step(batches[i % len(batches)]))
    eager_ms = 1e3 * statistics.median(times["eager"])
    for how in steps:
        ms = 1e3 * statistics.median(times[how])
        gap = max(abs(a - b) / abs(a) for a, b in zip(curves["eager"], curves[how], strict=True))
        tail = curves[how][-min(20, len(curves[how])) :]
        print(f"| {label} | {how} | {ms:.1f} | {eager_ms / ms:.2f}x | {first_s[how]:.1f} | {graphs[how]} "
              f"| {sum(breaks[how].values())} | {gap:.2e} | {curves[how][0]:.3f} -> {sum(tail) / len(tail):.3f} |",
              flush=True)  # fmt: skip
        for reason, count in sorted(breaks[how].items(), key=lambda kv: -kv[1])[:8]:
            print(f"    graph break x{count}: {reason[:300]}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    names = "; ".join(f"{i} {c[0]}" for i, c in enumerate(CASES))
    parser.add_argument("--cases", type=int, nargs="+", default=list(range(len(CASES))), help=f"by index: {names}")
    parser.add_argument("--steps", type=int, default=10, help="timed steps per variant")
    parser.add_argument("--curve-steps", type=int, default=200, help="steps of the eager vs compiled loss curves")
    parser.add_argument("--how", nargs="+", default=["modules", "loss"], choices=["modules", "loss"])
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--fp32", action="store_true", help="fp32 and contiguous instead of what auto runs here")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    set_determinism(True, torch.device("cpu"))  # as training runs (train.deterministic)
    print(f"torch {torch.__version__}, {args.threads} thread(s), CPU; {args.steps} timed steps, curves over "
          f"{args.curve_steps}")  # fmt: skip
    print("| case | step | ms/step | vs eager | first 2 calls s | graphs | graph breaks | max loss gap "
          "| loss: first -> last 20 |")  # fmt: skip
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for name, recipe_name, overrides, hw in (CASES[i] for i in args.cases):
        run_case(name, load_recipe(recipe_name, list(overrides)), hw, args)


if __name__ == "__main__":
    main()
