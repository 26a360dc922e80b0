"""Training end to end on real scripted episodes: learning, exact resume, clear errors, DDP on gloo."""

from __future__ import annotations

import csv
import os
from pathlib import Path

import pytest
import torch
import torch.distributed as dist
import torch.multiprocessing as mp

from maeact.checkpoint import CheckpointError, read_checkpoint
from maeact.cli import run_train_cli
from maeact.config import RecipeConfig, RecipeError, load_recipe
from maeact.modules.heads import TaskHeads
from maeact.precision import cpu_has_native_bf16, resolve_amp, resolve_training_channels_last
from maeact.training import DistContext, RunFolderError, total_steps, train
from maeact.training.hooks import truncate_scalars
from maeact.training.seeding import set_determinism
from tests.conftest import TINY_MAE_ACT
from tests.scripts import ROOT

# The MAE-ACT U+K+H row (every loss term, the prototype, mixture queries, task heads) at toy size.
TINY = [
    *TINY_MAE_ACT,
    "loss.latent=true",
    "train.lr=1e-3",
    "train.lr_backbone=1e-3",
    "train.device=cpu",
    "train.num_threads=1",
    "train.log_every=1",
    "train.val_batches=2",
]


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("cache")


def tiny(root: Path, cache: Path, out: Path, *overrides: str) -> RecipeConfig:
    return load_recipe(None, [*TINY, f"data.root={root}", f"data.cache_dir={cache}", f"out={out}", *overrides])


def scalars(out: Path, name: str) -> list[tuple[int, float]]:
    with open(out / "metrics" / "scalars" / f"{name}.csv") as f:
        return [(int(step), float(value)) for step, value in csv.reader(f)]


def test_loss_goes_down_and_run_folder_is_complete(tiny_dataset_root, cache_dir, tmp_path):
    out = train(
        tiny(tiny_dataset_root, cache_dir, tmp_path / "run", "train.steps=50", "train.val_every=25"), progress=False
    )
    losses = [v for _, v in scalars(out, "train/total_loss")]
    assert len(losses) == 50
    assert sum(losses[-5:]) / 5 < 0.3 * sum(losses[:5]) / 5
    for name in ("config.yaml", "last.pt", "best.pt"):
        assert (out / name).is_file()
    assert load_recipe(out / "config.yaml").model.queries == "mixture"
    val = scalars(out, "val/total_loss")
    assert [s for s, _ in val] == [25, 50]
    last, best = read_checkpoint(out / "last.pt"), read_checkpoint(out / "best.pt")
    assert last["step"] == 50 and last["best_val_loss"] == pytest.approx(min(v for _, v in val))
    assert best["step"] == min(val, key=lambda sv: sv[1])[0]
    assert last["optimizer"] is not None and best["optimizer"] is None and best["rng"] == []  # best: weights only
    assert not list(out.glob(".*.tmp"))  # atomic writes leave nothing behind


def test_resume_equals_uninterrupted_run(tiny_dataset_root, cache_dir, tmp_path):
    common = ("train.val_every=2", "train.ckpt_every=2")
    whole = train(tiny(tiny_dataset_root, cache_dir, tmp_path / "whole", "train.steps=6", *common), progress=False)
    split = tmp_path / "split"
    train(tiny(tiny_dataset_root, cache_dir, split, "train.steps=3", *common), progress=False)
    first_launch_s = read_checkpoint(split / "last.pt")["extra"]["wall_s"]
    train(tiny(tiny_dataset_root, cache_dir, split, "train.steps=6", "resume=true", *common), progress=False)
    a, b = read_checkpoint(whole / "last.pt"), read_checkpoint(split / "last.pt")
    assert a["step"] == b["step"] == 6
    assert a["model"].keys() == b["model"].keys()
    for key in a["model"]:
        assert torch.equal(a["model"][key], b["model"][key]), key
    for sa, sb in zip(a["optimizer"]["state"].values(), b["optimizer"]["state"].values(), strict=True):
        assert all(torch.equal(sa[k], sb[k]) for k in sa)
    assert a["best_val_loss"] == b["best_val_loss"]
    assert scalars(whole, "train/total_loss") == scalars(split, "train/total_loss")
    # the run's wall time counts both launches: the second goes on from what the first's last.pt recorded
    wall = scalars(split, "train/wall_s")
    seconds = [v for _, v in wall]
    assert [s for s, _ in wall] == list(range(1, 7)) and seconds == sorted(set(seconds))
    assert seconds[2] < first_launch_s < seconds[3] < b["extra"]["wall_s"]
    assert b["extra"]["wall_s_from_step"] == 0  # the clock covers the whole run
    # the record reproduces the run, not the launch: a resumed run's config.yaml is the uninterrupted one's
    recorded = (split / "config.yaml").read_text().replace(str(split), str(whole))
    assert recorded == (whole / "config.yaml").read_text()
    assert load_recipe(split / "config.yaml").resume is False


def test_resumed_legacy_checkpoint_says_where_its_clock_starts(tiny_dataset_root, cache_dir, tmp_path):
    """A last.pt written before runs kept a clock: the resumed run's wall_s covers only the new launches, and
    its checkpoints say from which step (a study job writes it into timing.json), not a whole-run figure."""
    out, common = tmp_path / "run", ("train.val_every=2", "train.ckpt_every=2")
    train(tiny(tiny_dataset_root, cache_dir, out, "train.steps=3", *common), progress=False)
    legacy = torch.load(out / "last.pt", weights_only=True)
    del legacy["extra"]["wall_s"], legacy["extra"]["wall_s_from_step"]
    torch.save(legacy, out / "last.pt")
    train(tiny(tiny_dataset_root, cache_dir, out, "train.steps=6", "resume=true", *common), progress=False)
    extra = read_checkpoint(out / "last.pt")["extra"]
    assert extra["wall_s_from_step"] == 3 and extra["wall_s"] > 0
    assert [s for s, _ in scalars(out, "train/wall_s")] == list(range(1, 7))


@pytest.fixture
def torch_determinism():
    """Give the next test back torch's deterministic-mode setting (process-global) as it found it."""
    was, warn_only = torch.are_deterministic_algorithms_enabled(), torch.is_deterministic_algorithms_warn_only_enabled()
    yield
    torch.use_deterministic_algorithms(was, warn_only=warn_only)


def test_training_sets_torchs_deterministic_mode_as_configured(tiny_dataset_root, cache_dir, tmp_path,
                                                               torch_determinism):  # fmt: skip
    train(tiny(tiny_dataset_root, cache_dir, tmp_path / "off", "train.steps=1", "train.deterministic=false"),
          progress=False)  # fmt: skip
    assert not torch.are_deterministic_algorithms_enabled()
    train(tiny(tiny_dataset_root, cache_dir, tmp_path / "on", "train.steps=1"), progress=False)
    assert torch.are_deterministic_algorithms_enabled()  # the default


def test_task_head_gradients_repeat_bit_for_bit_at_two_threads(torch_determinism):
    """The task heads' per-sample weight lookup (backward: ``index_put_`` with ``accumulate``) sums in thread
    order above one thread, which is what made two-thread runs from one seed part; deterministic mode fixes
    the order. At the six-task size (6 heads, D 256, batch 48)."""
    heads = TaskHeads(256, 14, 6).train()
    g = torch.Generator().manual_seed(0)
    hidden, upstream = torch.randn(48, 4, 256, generator=g), torch.randn(48, 4, 14, generator=g)
    probs = torch.nn.functional.one_hot(torch.arange(48) % 6, 6).float()

    def distinct_gradients(repeats: int = 12) -> int:
        seen = set()
        for _ in range(repeats):
            heads.zero_grad()
            action, _ = heads(hidden, probs)
            (action * upstream).sum().backward()
            seen.add(torch.cat([p.grad.flatten() for p in heads.action_heads.parameters()]).numpy().tobytes())
        return len(seen)

    threads = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        set_determinism(False, torch.device("cpu"))
        loose = distinct_gradients()
        set_determinism(True, torch.device("cpu"))
        exact = distinct_gradients()
    finally:
        torch.set_num_threads(threads)
    print(f"\ndistinct gradients in 12 backward passes at 2 threads: {loose} without deterministic mode, {exact} with")
    assert exact == 1


def test_resume_drops_rows_logged_after_the_checkpoint(tmp_path):
    (tmp_path / "train").mkdir()
    (tmp_path / "train" / "loss.csv").write_text("1,3.0\n2,2.0\n3,1.5\n")
    truncate_scalars(tmp_path, step=2)  # last.pt was at step 2 when the run stopped at 3
    assert (tmp_path / "train" / "loss.csv").read_text() == "1,3.0\n2,2.0\n"


def test_steps_from_epochs_are_acts_count():
    cfg = load_recipe("act_separate_transfer_cube").train
    assert total_steps(cfg, num_train_episodes=40, num_tasks=1) == 10_000  # REFERENCE.md: ~10k steps
    assert total_steps(cfg, num_train_episodes=80, num_tasks=2) == 10_000  # same samples per episode
    assert total_steps(cfg, num_train_episodes=40, num_tasks=1, world_size=2) == 5_000


def test_bad_recipe_key_is_one_line(tmp_path):
    with pytest.raises(RecipeError, match=r"^unknown recipe key 'train\.lrr' .*did you mean 'train\.lr'\?$"):
        run_train_cli(["recipe=mini/act_separate_transfer_cube", "train.lrr=1e-4", f"out={tmp_path}"])


def test_missing_dataset_folder_is_one_line(tmp_path):
    recipe = tiny(tmp_path / "nowhere", tmp_path / "cache", tmp_path / "run", "train.steps=2")
    with pytest.raises(FileNotFoundError) as err:
        train(recipe, progress=False)
    message = str(err.value)
    assert "\n" not in message
    assert f"dataset folder {tmp_path / 'nowhere' / 'sim_transfer_cube_scripted'}" in message
    assert "maeact collect --task transfer_cube" in message


def test_resume_with_another_architecture_is_one_line(tiny_dataset_root, cache_dir, tmp_path):
    out = tmp_path / "run"
    train(tiny(tiny_dataset_root, cache_dir, out, "train.steps=1"), progress=False)
    with pytest.raises(CheckpointError) as err:
        train(tiny(tiny_dataset_root, cache_dir, out, "train.steps=2", "resume=true", "model.hidden_dim=64"))
    message = str(err.value)
    assert "\n" not in message
    assert message.startswith(f"checkpoint {out / 'last.pt'} holds another architecture: ")
    assert "has shape [32, 21] in the checkpoint but [64, 21] in the model" in message
    assert "model.hidden_dim 32 (checkpoint) vs 64 (recipe)" in message
    assert message.endswith("resume with the recipe of that run, or pick a new out= folder")
    with pytest.raises(RunFolderError, match=r"already holds last\.pt; continue it with resume=true"):
        train(tiny(tiny_dataset_root, cache_dir, out, "train.steps=2"))


def test_image_policy_with_amp_and_channels_last(tiny_dataset_root, cache_dir, tmp_path):
    recipe = tiny(
        tiny_dataset_root,
        cache_dir,
        tmp_path / "run",
        "data.tasks=[transfer_cube]",
        "model.observation=images",
        "model.queries=positional",
        "model.heads=shared",
        "loss.latent=false",
        "train.steps=2",
        "train.amp=true",
        "train.channels_last=true",
    )
    out = train(recipe, progress=False)
    assert all(torch.isfinite(torch.tensor(v)) for _, v in scalars(out, "train/total_loss"))
    assert "module.0.module.body.conv1.weight" in read_checkpoint(out / "last.pt")["model"]


def test_auto_precision_is_recorded_and_resumes(tiny_dataset_root, cache_dir, tmp_path):
    """``auto`` resolves before config.yaml is written (bf16 + channels-last for an image policy where bf16 is
    native, fp32 and contiguous where it is not; bf16 for a two-task state-only one where it is native; no
    compile on a CPU), and a resume with ``auto`` again is the same optimisation setting."""
    image = ["data.tasks=[transfer_cube]", "model.observation=images", "model.queries=positional",
             "model.heads=shared", "loss.latent=false", "train.steps=2", "train.ckpt_every=1"]  # fmt: skip
    out = train(tiny(tiny_dataset_root, cache_dir, tmp_path / "img", *image), progress=False)
    recorded = load_recipe(out / "config.yaml").train
    assert (recorded.amp, recorded.channels_last) == (cpu_has_native_bf16(), cpu_has_native_bf16())
    again = tiny(tiny_dataset_root, cache_dir, tmp_path / "img", *image, "train.steps=3", "resume=true")
    assert again.train.amp == "auto"
    train(again, progress=False)
    assert read_checkpoint(out / "last.pt")["step"] == 3
    state = train(tiny(tiny_dataset_root, cache_dir, tmp_path / "state", "train.steps=1"), progress=False)
    recorded = load_recipe(state / "config.yaml").train
    assert (recorded.amp, recorded.channels_last, recorded.compile) == (cpu_has_native_bf16(), False, False)


@pytest.mark.parametrize("native", [True, False])
def test_auto_chooses_bf16_for_images_and_multi_task_state_and_no_compile(native, monkeypatch):
    """``auto``: bf16 for image policies and for state-only policies of 2+ tasks where bf16 is native (1.60x a
    step, learns the same), fp32 for a one-task state-only policy (no gain) and where bf16 is emulated;
    no torch.compile (not measured to pay anywhere yet); an explicit setting wins, so a study job's pinned
    precision does."""
    import maeact.precision as precision
    from maeact.study.manifest import load_study

    monkeypatch.setattr(precision, "cpu_has_native_bf16", lambda: native)
    cpu = torch.device("cpu")

    def resolved(recipe: str, *overrides: str, device: torch.device = cpu) -> tuple:
        cfg = precision.resolve_training_precision(load_recipe(recipe, list(overrides)), device).train
        return cfg.amp, cfg.channels_last, cfg.compile

    assert resolved("mini/mae_act_ukh") == resolved("mini/act_unified") == (native, False, False)
    assert resolved("mini/act_separate_transfer_cube") == (False, False, False)
    assert resolved("mini/act_separate_transfer_cube_images") == (native, native, False)
    assert resolved("mini/mae_act_ukh", "train.amp=false", "train.compile=true") == (False, False, True)
    assert resolved("mini/act_separate_transfer_cube", "train.amp=true", "train.compile=false") == (True, False, False)
    assert not precision.resolve_compile("auto", torch.device("cuda")) and not precision.resolve_compile("auto", cpu)
    study = load_study(ROOT / "studies" / "six-tasks-long")
    job = next(j for j in study.jobs if len(j.tasks) > 1)  # a multi-task state-only row, pinned to fp32
    assert job.precision == "fp32" and resolved(job.recipe, *job.overrides)[0] is False
    with pytest.raises(RecipeError, match=r"train\.compile must be true, false or auto, got 'fast'"):
        load_recipe("mini/act_separate_transfer_cube", ["train.compile=fast"])


def test_native_bf16_is_read_from_the_cpu_flags(tmp_path):
    with_amx, without = tmp_path / "amx", tmp_path / "plain"
    with_amx.write_text("processor\t: 0\nflags\t\t: fpu sse avx512f amx_bf16 amx_tile\n")
    without.write_text("processor\t: 0\nflags\t\t: fpu sse avx2 avx512f\n")
    assert cpu_has_native_bf16(with_amx) and not cpu_has_native_bf16(without)
    assert not cpu_has_native_bf16(tmp_path / "missing")
    cpu = torch.device("cpu")
    assert resolve_amp(True, "state", cpu) and not resolve_amp(False, "images", cpu)
    assert resolve_amp("auto", "images", cpu) == cpu_has_native_bf16() and not resolve_amp("auto", "state", cpu)
    assert resolve_amp("auto", "state", cpu, tasks=2) == cpu_has_native_bf16()


def test_training_channels_last_follows_the_device_and_bf16():
    """``auto``: channels-last for an image policy on CUDA, and on a CPU only under bf16 autocast (fp32 CPU
    convolutions ran slower channels-last, bench/train.py); never for a state-only policy; a bool wins."""
    cpu, cuda = torch.device("cpu"), torch.device("cuda")
    assert resolve_training_channels_last("auto", "images", cuda, amp=False)
    assert resolve_training_channels_last("auto", "images", cpu, amp=True)
    assert not resolve_training_channels_last("auto", "images", cpu, amp=False)
    assert not resolve_training_channels_last("auto", "state", cuda, amp=True)
    assert resolve_training_channels_last(True, "state", cpu, amp=False)
    assert not resolve_training_channels_last(False, "images", cuda, amp=True)


@pytest.mark.parametrize("native", [True, False])
def test_explicit_bf16_on_an_emulating_cpu_is_warned(native, monkeypatch, caplog):
    """``train.amp=true`` where oneDNN only emulates bf16 runs, several times slower: the log says so."""
    import maeact.precision as precision

    monkeypatch.setattr(precision, "cpu_has_native_bf16", lambda: native)
    with caplog.at_level("WARNING", logger="maeact.precision"):
        recipe = load_recipe("mini/act_separate_transfer_cube", ["train.amp=true"])
        recipe = precision.resolve_training_precision(recipe, torch.device("cpu"))
        precision.warn_if_emulated_bf16(True, torch.device("cuda"))  # never about a GPU
    assert recipe.train.amp is True  # the explicit setting still wins
    warned = [r.getMessage() for r in caplog.records if "emulates" in r.getMessage()]
    if native:
        assert warned == []
    else:
        assert len(warned) == 1 and "train.amp=auto picks fp32 here" in warned[0]


def test_bad_precision_value_is_one_line():
    with pytest.raises(RecipeError, match=r"train\.amp must be true, false or auto, got 'maybe'"):
        load_recipe("mini/act_separate_transfer_cube", ["train.amp=maybe"])


def _average_worker(rank: int, port: int, queue) -> None:
    os.environ.update(MASTER_ADDR="127.0.0.1", MASTER_PORT=str(port))
    dist.init_process_group("gloo", rank=rank, world_size=2)
    try:
        params = [torch.nn.Parameter(torch.zeros(3)) for _ in range(3)]
        params[0].grad = torch.full((3,), float(rank + 1))  # both ranks: (1 + 2) / 2
        params[1].grad = torch.ones(3) * 4 if rank == 0 else None  # one rank: (4 + 0) / 2
        DistContext(rank=rank, world_size=2).average_gradients(params)  # params[2]: no rank -> stays None
        queue.put((rank, [None if p.grad is None else p.grad.tolist() for p in params]))
    finally:
        dist.destroy_process_group()


@pytest.mark.simulation  # a fresh interpreter or processes
def test_gradient_mean_over_ranks_keeps_unused_parameters_gradient_free():
    from maeact.pool import fresh_context

    queue = fresh_context().Queue()  # fresh ranks, forked from a server that imported torch once
    port = 29500 + os.getpid() % 1000
    mp.start_processes(_average_worker, args=(port, queue), nprocs=2, start_method="forkserver")
    results = dict(queue.get(timeout=30) for _ in range(2))
    for grads in results.values():
        assert grads == [[1.5] * 3, [2.0] * 3, None]
