"""Unit tests of the policy's building blocks (tiny sizes; no reference-size forward)."""

from __future__ import annotations

import math

import pytest
import torch
from omegaconf import OmegaConf
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchvision.models import resnet18

from maeact.modules.backbone import (
    BackboneWeightsError,
    BackboneWeightsNotFoundError,
    ImageBackbone,
    ImageTokens,
    StateTokens,
    resnet18_body,
    sine_positions_2d,
)
from maeact.modules.config import ModelConfig
from maeact.modules.cvae import PosteriorEncoder, sinusoid_table
from maeact.modules.embeddings import ExpertQueries, PositionalQueries, freeze_for_inference
from maeact.modules.heads import SharedHead, TaskHeads
from maeact.modules.prototype import TaskPrototype
from maeact.modules.transformer import TransformerDecoder, TransformerEncoder

D, C, A, B = 16, 6, 14, 4


# ---------------------------------------------------------------- config
def test_config_defaults_are_act_and_valid():
    cfg = ModelConfig()
    assert (cfg.hidden_dim, cfg.ff_dim, cfg.nheads, cfg.chunk_size, cfg.latent_dim) == (512, 3200, 8, 100, 32)
    assert (cfg.enc_layers, cfg.cvae_layers, cfg.decoder_layers) == (4, 4, 1)
    assert cfg.cameras == ["top"] and cfg.backbone.weights is None
    assert not cfg.has_prototype


@pytest.mark.parametrize(
    ("queries", "heads", "expected"),
    [
        ("positional", "shared", False),
        ("positional", "task", True),
        ("expert", "shared", True),
        ("mixture", "task", True),
    ],
)
def test_has_prototype(queries, heads, expected):
    assert ModelConfig(queries=queries, heads=heads, num_tasks=2).has_prototype is expected
    assert ModelConfig(queries=queries, heads=heads, num_tasks=2, prototype=True).has_prototype  # always asked


def test_prototype_off_where_the_decoder_reads_the_task_is_a_clear_error():
    assert not ModelConfig(prototype=False).has_prototype
    with pytest.raises(ValueError, match=r"model.prototype=false, but model.queries=mixture / model.heads=shared"):
        ModelConfig(queries="mixture", num_tasks=2, prototype=False)


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ({"queries": "moe"}, "model.queries must be one of positional|expert|mixture, got 'moe'"),
        ({"heads": "multi"}, "model.heads must be one of shared|task, got 'multi'"),
        ({"selection": "oracle"}, "model.selection must be one of prototype|teacher, got 'oracle'"),
        ({"observation": "pixels"}, "model.observation must be one of images|state, got 'pixels'"),
        ({"backbone": {"name": "resnet50"}}, "model.backbone.name must be one of resnet18, got 'resnet50'"),
        ({"nheads": 7}, "model.hidden_dim must be divisible by model.nheads, got 512 and 7"),
        ({"num_tasks": 0}, "model.num_tasks must be a positive integer, got 0"),
        ({"dropout": 1.0}, "model.dropout must be in [0, 1), got 1.0"),
        ({"cameras": []}, "model.cameras must name at least one camera"),
        ({"observation": "state"}, "model.env_state_dim must be a positive integer when model.observation is state"),
    ],
)
def test_config_errors_name_field_and_allowed_values(override, message):
    merged = OmegaConf.merge(OmegaConf.structured(ModelConfig), override)
    with pytest.raises(ValueError) as err:
        OmegaConf.to_object(merged)
    assert message in str(err.value)
    assert "\n" not in str(err.value)


def test_config_from_omegaconf_recipe():
    recipe = {"queries": "mixture", "heads": "task", "num_tasks": 2, "cameras": ["top", "angle"]}
    cfg = OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(ModelConfig), recipe))
    assert isinstance(cfg, ModelConfig) and cfg.cameras == ["top", "angle"] and cfg.has_prototype


# ---------------------------------------------------------------- backbone
def test_backbone_batchnorm_is_frozen_buffers_and_conv_count():
    body = resnet18_body()
    names = [name for name, _ in body.named_parameters()]
    assert not any("bn" in name or "downsample.1" in name for name in names)
    assert sum(p.numel() for p in body.parameters()) == 11_166_912
    buffers = dict(body.named_buffers())
    assert {"bn1.weight", "bn1.bias", "bn1.running_mean", "bn1.running_var"} <= set(buffers)


def test_backbone_weights_missing_file(tmp_path):
    path = tmp_path / "nope.pth"
    with pytest.raises(BackboneWeightsNotFoundError) as err:
        ImageBackbone(str(path))
    assert isinstance(err.value, FileNotFoundError)
    assert str(path) in str(err.value) and "model.backbone.weights" in str(err.value)


@pytest.mark.parametrize("kind", ["wrong_keys", "wrong_shape", "not_a_state_dict"])
def test_backbone_weights_mismatch(tmp_path, kind):
    path = tmp_path / "weights.pth"
    if kind == "wrong_keys":
        torch.save({"encoder.conv.weight": torch.zeros(3)}, path)
    elif kind == "wrong_shape":
        state = resnet18().state_dict()
        state["conv1.weight"] = torch.zeros(32, 3, 7, 7)
        torch.save(state, path)
    else:
        torch.save([torch.zeros(3)], path)
    with pytest.raises(BackboneWeightsError) as err:
        ImageBackbone(str(path))
    assert isinstance(err.value, ValueError)
    message = str(err.value)
    assert str(path) in message and "model.backbone.weights" in message and "\n" not in message


def test_backbone_weights_load(tmp_path):
    net = resnet18()
    net.bn1.running_mean.uniform_()
    path = tmp_path / "resnet18.pth"
    torch.save(net.state_dict(), path)
    body = ImageBackbone(str(path)).body
    torch.testing.assert_close(body.conv1.weight, net.conv1.weight)
    torch.testing.assert_close(body.bn1.running_mean, net.bn1.running_mean)


def test_backbone_normalises_uint8_and_shares_weights_across_cameras():
    backbone = ImageBackbone().eval()
    top = torch.randint(0, 256, (2, 3, 32, 48), dtype=torch.uint8)
    angle = torch.randint(0, 256, (2, 3, 32, 48), dtype=torch.uint8)
    with torch.no_grad():
        both = backbone(top, angle)
        alone = backbone(angle)
        mean = torch.tensor([0.485, 0.456, 0.406]).view(1, 3, 1, 1)
        std = torch.tensor([0.229, 0.224, 0.225]).view(1, 3, 1, 1)
        manual = backbone.body((top.float() / 255 - mean) / std)
    assert both.shape == (2, 2, 512, 1, 2)
    torch.testing.assert_close(both[:, 1], alone[:, 0])
    torch.testing.assert_close(both[:, 0], manual)


def test_sine_positions_match_detr_formula():
    h, w, dim = 3, 5, 16
    pos = sine_positions_2d(h, w, dim)
    assert pos.shape == (h * w, dim)
    r, c = 1, 3
    y, x = (r + 1) / h * 2 * math.pi, (c + 1) / w * 2 * math.pi
    row = pos[r * w + c]
    per_axis = dim // 2
    for k in range(per_axis):
        freq = 10000 ** (2 * (k // 2) / per_axis)
        trig = math.sin if k % 2 == 0 else math.cos
        assert row[k].item() == pytest.approx(trig(y / freq), abs=1e-5)
        assert row[per_axis + k].item() == pytest.approx(trig(x / freq), abs=1e-5)


def test_image_tokens_concatenate_cameras():
    tokens_module = ImageTokens(D)
    features = torch.randn(B, 2, 512, 3, 5)
    tokens, pos = tokens_module(features)
    assert tokens.shape == pos.shape == (B, 2 * 15, D)
    torch.testing.assert_close(pos[:, :15], pos[:, 15:])
    single, _ = tokens_module(features[:, 1:])
    torch.testing.assert_close(tokens[:, 15:], single)


def test_state_tokens():
    tokens, pos = StateTokens(21, D)(torch.randn(B, 21))
    assert tokens.shape == pos.shape == (B, 1, D)


# ---------------------------------------------------------------- cvae
def _posterior() -> PosteriorEncoder:
    return PosteriorEncoder(14, A, C, latent_dim=8, dim=D, num_layers=2, nheads=4, ff_dim=32, dropout=0.1).eval()


def test_sinusoid_table_values():
    table = sinusoid_table(7, 8)
    p, i = 5, 3
    assert table[p, 2 * i].item() == pytest.approx(math.sin(p / 10000 ** (2 * i / 8)), abs=1e-6)
    assert table[p, 2 * i + 1].item() == pytest.approx(math.cos(p / 10000 ** (2 * i / 8)), abs=1e-6)


def test_cvae_zero_latent_without_action():
    mu, logvar, z = _posterior()(torch.randn(B, 14))
    assert mu.shape == logvar.shape == z.shape == (B, 8)
    assert not mu.any() and not logvar.any() and not z.any()


def test_cvae_pad_mask_hides_padded_actions():
    posterior = _posterior()
    qpos, action = torch.randn(B, 14), torch.randn(B, C, A)
    is_pad = torch.zeros(B, C, dtype=torch.bool)
    is_pad[:, 4:] = True
    is_pad[0, 2:] = True
    mu, logvar, _ = posterior(qpos, action, is_pad)
    changed = torch.where(is_pad.unsqueeze(-1), torch.randn_like(action) * 100, action)
    mu2, logvar2, _ = posterior(qpos, changed, is_pad)
    torch.testing.assert_close(mu, mu2)
    torch.testing.assert_close(logvar, logvar2)
    valid_changed = action.clone()
    valid_changed[:, 0] += 1.0
    mu3, _, _ = posterior(qpos, valid_changed, is_pad)
    assert not torch.allclose(mu, mu3)


def test_cvae_samples_under_deterministic_exploration():
    posterior = _posterior()
    qpos, action = torch.randn(B, 14), torch.randn(B, C, A)
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        mu, logvar, z = posterior(qpos, action)
        mu2, _, z2 = posterior(qpos, action)
    torch.testing.assert_close(mu, mu2)
    assert not torch.allclose(z, mu) and not torch.allclose(z, z2)
    eps = (z - mu) / (0.5 * logvar).exp()
    assert 0.5 < eps.std().item() < 1.5


def test_cvae_rejects_a_single_step_action():
    with pytest.raises(ValueError, match="'action' must be a chunk"):
        _posterior()(torch.randn(B, 14), torch.randn(B, 14))


# ---------------------------------------------------------------- transformer
def test_encoder_and_decoder_shapes_and_query_positions():
    encoder = TransformerEncoder(2, D, 4, 32, 0.0).eval()
    decoder = TransformerDecoder(3, D, 4, 32, 0.0).eval()
    tokens, pos = torch.randn(B, 9, D), torch.randn(B, 9, D)
    memory = encoder(tokens, pos)
    assert memory.shape == (B, 9, D)
    same = torch.randn(1, 1, D).expand(B, C, D)
    hidden = decoder(memory, pos, same)
    assert hidden.shape == (B, C, D)
    # zero targets: with identical queries every chunk step decodes the same vector
    torch.testing.assert_close(hidden, hidden[:, :1].expand_as(hidden))
    distinct = decoder(memory, pos, torch.randn(B, C, D))
    assert not torch.allclose(distinct[:, 0], distinct[:, 1])
    # positions enter attention: the memory depends on them
    assert not torch.allclose(memory, encoder(tokens, torch.zeros_like(pos)))


# ---------------------------------------------------------------- prototype
def test_prototype_mean_pool_linear_softmax():
    psi = TaskPrototype(D, 3)
    memory = torch.randn(B, 9, D)
    logits, probs = psi(memory)
    torch.testing.assert_close(logits, psi.classifier(memory.mean(1)))
    torch.testing.assert_close(probs, logits.softmax(-1))


# ---------------------------------------------------------------- queries
def test_positional_queries_broadcast():
    module = PositionalQueries(C, D)
    queries = module(torch.randn(B, 9, D))
    assert queries.shape == (B, C, D)
    for b in range(B):
        torch.testing.assert_close(queries[b], module.query_embed.weight)


def _probs(rows: list[list[float]]) -> torch.Tensor:
    return torch.tensor(rows).requires_grad_()


def test_expert_queries_argmax_and_mixture_in_eval():
    torch.manual_seed(0)
    expert = ExpertQueries(3, C, D, mixture=False).eval()
    mixture = ExpertQueries(3, C, D, mixture=True).eval()
    mixture.load_state_dict(expert.state_dict())
    probs = torch.tensor([[0.1, 0.7, 0.2], [0.5, 0.2, 0.3]])
    e = expert.expert_embeddings()
    assert e.shape == (3, C, D)
    torch.testing.assert_close(e[1], expert.proj[1](expert.phi[1]))
    torch.testing.assert_close(expert(probs), e[[1, 0]])
    torch.testing.assert_close(mixture(probs), torch.einsum("bn,ncd->bcd", probs, e))


def test_frozen_expert_embeddings_are_computed_once_and_dropped_by_training_or_loading():
    """A frozen bank computes e once per autocast setting in eval mode without grad, exactly what a fresh
    computation gives; with grad, in training mode, after train() or load_state_dict it computes afresh, so
    gradients still reach phi and W and new weights are never served stale. Unfrozen, nothing is kept."""
    torch.manual_seed(0)
    module = ExpertQueries(3, C, D, mixture=True).eval()
    with torch.no_grad():
        assert module.expert_embeddings() is not module.expert_embeddings()  # not frozen: nothing kept
        freeze_for_inference(module)
        first = module.expert_embeddings()
        assert module.expert_embeddings() is first  # reused
        assert torch.equal(first, module._project())  # bit for bit
        with torch.autocast("cpu", dtype=torch.bfloat16):
            assert module.expert_embeddings().dtype == torch.bfloat16  # its own, not the fp32 one cast
        assert module.expert_embeddings() is first
        with torch.enable_grad():
            assert module.expert_embeddings().requires_grad  # with grad: computed afresh
        other = ExpertQueries(3, C, D, mixture=True)
        module.load_state_dict(other.state_dict())
        assert torch.equal(module.expert_embeddings(), other._project())
        freeze_for_inference(module)
        module.train().eval()  # training drops it (a fused AdamW step bumps no version counter to tell)
        module.proj[0].weight.add_(1.0)
        assert torch.equal(module.expert_embeddings(), module._project())
    assert module.train().expert_embeddings().requires_grad


def _nonzero(grad: torch.Tensor | None) -> bool:
    return grad is not None and bool(grad.abs().sum() > 0)


def _grads(module: ExpertQueries, probs: torch.Tensor, task_id: torch.Tensor, sample: int):
    queries = module(probs, task_id)
    params = [module.phi, *(proj.weight for proj in module.proj)]
    return torch.autograd.grad(queries[sample].square().sum(), [*params, probs], allow_unused=True)


def test_mixture_routes_gradient_to_own_expert_only():
    torch.manual_seed(0)
    mixture = ExpertQueries(3, C, D, mixture=True).train()
    probs = _probs([[0.2, 0.5, 0.3], [0.6, 0.1, 0.3]])
    task_id = torch.tensor([2, 0])
    for sample, own in ((0, 2), (1, 0)):
        g_phi, *g_proj, g_probs = _grads(mixture, probs, task_id, sample)
        for i in range(3):
            assert _nonzero(g_phi[i]) is (i == own)
            assert _nonzero(g_proj[i]) is (i == own)
        assert (g_probs[sample] != 0).all(), "psi learns through every mixture weight"
        assert not g_probs[1 - sample].any()
    # eval mode: no routing, every expert with non-zero weight receives gradient
    g_phi, *_ = _grads(mixture.eval(), probs, task_id, 0)
    assert all(_nonzero(g_phi[i]) for i in range(3))


def test_expert_argmax_routing_and_teacher_selection():
    torch.manual_seed(0)
    expert = ExpertQueries(3, C, D, mixture=False).train()
    probs = _probs([[0.2, 0.5, 0.3]])
    e = expert.expert_embeddings().detach()
    # prototype selection picks task 1; the sample is task 1 -> only phi_1 learns
    g_phi = _grads(expert, probs, torch.tensor([1]), 0)[0]
    assert [_nonzero(g_phi[i]) for i in range(3)] == [False, True, False]
    # the sample is task 0 but psi picks 1: the wrong expert is used but detached
    torch.testing.assert_close(expert(probs, torch.tensor([0])), e[[1]])
    g_phi = _grads(expert, probs, torch.tensor([0]), 0)[0]
    assert not _nonzero(g_phi)
    # teacher selection uses the label in training
    teacher = ExpertQueries(3, C, D, mixture=False, teacher=True).train()
    teacher.load_state_dict(expert.state_dict())
    torch.testing.assert_close(teacher(probs, torch.tensor([2])), e[[2]])
    g_phi = _grads(teacher, probs, torch.tensor([2]), 0)[0]
    assert [_nonzero(g_phi[i]) for i in range(3)] == [False, False, True]


@pytest.mark.parametrize("mixture", [False, True])
def test_expert_queries_ignore_task_id_in_eval(mixture):
    module = ExpertQueries(3, C, D, mixture=mixture, teacher=True).eval()
    probs = torch.tensor([[0.1, 0.7, 0.2], [0.5, 0.2, 0.3]])
    reference = module(probs)
    torch.testing.assert_close(module(probs, torch.tensor([2, 2])), reference)
    torch.testing.assert_close(module(probs, torch.tensor([0, 1])), reference)


# ---------------------------------------------------------------- heads
def test_shared_head_shapes():
    action, is_pad = SharedHead(D, A)(torch.randn(B, C, D))
    assert action.shape == (B, C, A) and is_pad.shape == (B, C)


def test_task_heads_select_by_argmax_and_teacher_in_training():
    heads = TaskHeads(D, A, 3).eval()
    hidden = torch.randn(2, C, D)
    probs = torch.tensor([[0.1, 0.2, 0.7], [0.8, 0.1, 0.1]])
    action, is_pad = heads(hidden, probs, torch.tensor([0, 1]))
    torch.testing.assert_close(action[0], heads.action_heads[2](hidden[0]))
    torch.testing.assert_close(action[1], heads.action_heads[0](hidden[1]))
    torch.testing.assert_close(is_pad, heads.is_pad_head(hidden).squeeze(-1))
    teacher = TaskHeads(D, A, 3, teacher=True)
    teacher.load_state_dict(heads.state_dict())
    trained, _ = teacher.train()(hidden, probs, torch.tensor([1, 1]))
    torch.testing.assert_close(trained[0], heads.action_heads[1](hidden[0]))
    evaluated, _ = teacher.eval()(hidden, probs, torch.tensor([1, 1]))
    torch.testing.assert_close(evaluated, action)
