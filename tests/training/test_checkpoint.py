"""Checkpoint format: round trip, atomic writes, RNG capture, and one-line errors for files we cannot use."""

from __future__ import annotations

import random
from pathlib import Path

import numpy as np
import pytest
import torch

import maeact.checkpoint as ckpt
from maeact.checkpoint import (
    CheckpointError,
    capture_rng,
    load_model_state,
    load_policy,
    read_checkpoint,
    restore_rng,
    save_checkpoint,
)
from maeact.config import RecipeConfig, load_recipe
from maeact.data.normalize import NormStats
from maeact.modules import build_policy
from maeact.processor import PolicyProcessor
from tests.conftest import TINY_MAE_ACT

TINY = TINY_MAE_ACT


def tiny(*overrides: str) -> RecipeConfig:
    return load_recipe(None, [*TINY, *overrides])


def stats(num_tasks: int = 2, slots: int = 21) -> NormStats:
    owned = torch.zeros(num_tasks, slots, dtype=torch.bool)
    owned[0, :7] = True
    owned[1:, 7:] = True
    return NormStats(
        torch.randn(num_tasks, 14), torch.rand(num_tasks, 14) + 0.1, torch.randn(num_tasks, 14),
        torch.rand(num_tasks, 14) + 0.1, torch.randn(slots), torch.rand(slots) + 0.1, owned,
    )  # fmt: skip


def processor(num_tasks: int = 2, slots: int = 21) -> PolicyProcessor:
    tasks = ["transfer_cube", "insertion"][:num_tasks]
    return PolicyProcessor(
        stats(num_tasks, slots), tasks, render={"insertion": {"image_size": [60, 80], "shadows": False}}
    )


def write(path: Path, recipe: RecipeConfig, **kwargs) -> tuple[torch.nn.Module, NormStats]:
    policy, proc = build_policy(recipe.model), processor()
    save_checkpoint(path, recipe=recipe, policy=policy, processor=proc, step=7, best_val_loss=0.5, **kwargs)
    return policy, proc.stats


def test_round_trip_rebuilds_the_policy_from_the_checkpoint_alone(tmp_path):
    recipe = tiny("loss.latent=true", "train.lr=3e-4")
    policy, norm = write(tmp_path / "best.pt", recipe)
    loaded, loaded_recipe, loaded_processor = load_policy(tmp_path / "best.pt")
    loaded_stats = loaded_processor.stats
    # a task's settings written before multisampling was one read as the scene's 4 samples; an unseen task's are
    # the reference's
    assert loaded_processor.render_settings("insertion") == ((60, 80), False, 4)
    assert loaded_processor.render_settings("transfer_cube") == ((480, 640), True, 4)
    assert not loaded.training
    assert loaded_recipe == recipe
    for key, value in policy.state_dict().items():
        assert torch.equal(loaded.state_dict()[key], value)
    for key, value in norm.state_dict().items():
        assert torch.equal(loaded_stats.state_dict()[key], value) if torch.is_tensor(value) else value is True
    payload = read_checkpoint(tmp_path / "best.pt")
    assert payload["format"] == "maeact-checkpoint" and payload["version"] == ckpt.VERSION
    assert payload["step"] == 7 and payload["best_val_loss"] == 0.5 and payload["optimizer"] is None


def test_load_policy_does_not_need_the_imagenet_weights_file(tmp_path):
    recipe = tiny(
        "data.tasks=[transfer_cube]", "model.observation=images", "model.queries=positional", "model.heads=shared"
    )
    policy = build_policy(recipe.model)
    recipe.model.backbone.weights = str(tmp_path / "gone.pth")  # present where it trained, not here
    save_checkpoint(tmp_path / "img.pt", recipe=recipe, policy=policy, processor=processor(1, 7), step=1)
    loaded, loaded_recipe, _ = load_policy(tmp_path / "img.pt")
    assert loaded_recipe.model.backbone.weights == str(tmp_path / "gone.pth")
    assert torch.equal(
        loaded.state_dict()["module.0.module.body.conv1.weight"],
        policy.state_dict()["module.0.module.body.conv1.weight"],
    )


def test_writes_are_atomic(tmp_path, monkeypatch):
    path = tmp_path / "last.pt"
    write(path, tiny())
    before = path.read_bytes()

    def crash(obj, f, *args, **kwargs):
        Path(f).write_bytes(b"half a checkpoint")
        raise OSError("disk full")

    monkeypatch.setattr(ckpt.torch, "save", crash)
    with pytest.raises(OSError, match="disk full"):
        write(path, tiny())
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["last.pt"]


def test_rng_capture_restores_every_stream():
    sampler = torch.Generator().manual_seed(3)
    state = capture_rng(sampler)
    first = (torch.rand(3), np.random.rand(3), random.random(), torch.rand(3, generator=sampler))
    restore_rng(state, sampler)
    again = (torch.rand(3), np.random.rand(3), random.random(), torch.rand(3, generator=sampler))
    assert torch.equal(first[0], again[0]) and np.array_equal(first[1], again[1])
    assert first[2] == again[2] and torch.equal(first[3], again[3])


def test_not_a_checkpoint_is_one_line(tmp_path):
    text = tmp_path / "notes.pt"
    text.write_text("hello")
    with pytest.raises(CheckpointError, match=rf"^{text} is not a maeact checkpoint \(not a torch.save file\); pass"):
        load_policy(text)
    foreign = tmp_path / "foreign.pt"
    torch.save({"state_dict": {}}, foreign)
    with pytest.raises(
        CheckpointError, match=r"\(no format tag, expected 'maeact-checkpoint'\); pass a last.pt/best.pt"
    ):
        load_policy(foreign)
    with pytest.raises(FileNotFoundError, match=r"checkpoint .*missing\.pt not found"):
        load_policy(tmp_path / "missing.pt")


def test_newer_checkpoint_version_says_upgrade(tmp_path, monkeypatch):
    monkeypatch.setattr(ckpt, "VERSION", 99)
    write(tmp_path / "new.pt", tiny())
    monkeypatch.setattr(ckpt, "VERSION", 2)
    with pytest.raises(CheckpointError, match=r"has checkpoint version 99 .* reads up to version 2: upgrade maeact$"):
        read_checkpoint(tmp_path / "new.pt")


def test_checkpoint_from_before_the_processor_says_retrain(tmp_path, monkeypatch):
    monkeypatch.setattr(ckpt, "VERSION", 1)
    write(tmp_path / "old.pt", tiny())
    monkeypatch.setattr(ckpt, "VERSION", 2)
    with pytest.raises(
        CheckpointError, match=r"version 1 \(written by maeact .* before the policy processor\).*retrain it"
    ):
        load_policy(tmp_path / "old.pt")


def test_other_architecture_names_file_first_difference_and_fix(tmp_path):
    write(tmp_path / "last.pt", tiny())
    payload = read_checkpoint(tmp_path / "last.pt")
    wider = build_policy(tiny("model.hidden_dim=64").model)
    with pytest.raises(CheckpointError) as err:
        load_model_state(wider, payload, tmp_path / "last.pt", fix="use the recipe it was trained with")
    message = str(err.value)
    assert "\n" not in message
    assert message.startswith(f"checkpoint {tmp_path / 'last.pt'} holds another architecture: '")
    assert "in the checkpoint but [64, 21] in the model" in message
    assert message.endswith("reshaped tensors); use the recipe it was trained with")
    shared = build_policy(tiny("model.heads=shared").model)
    with pytest.raises(CheckpointError, match=r"the model's '.*' is missing from the checkpoint \(\d+ missing"):
        load_model_state(shared, payload, "last.pt", fix="x")
