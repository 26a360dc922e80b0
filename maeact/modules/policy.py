"""``build_policy``: every row of the ablation (paper Table 3) as one TensorDictSequential, from config alone.

Modules run in the order data flows: observation tokens -> CVAE posterior -> encoder -> prototype psi (if any)
-> decoder queries -> decoder -> action heads. Each module reads and writes the keys listed in its docstring.
"""

from __future__ import annotations

from typing import Any

from tensordict.nn import TensorDictSequential
from torch import nn

from maeact.keys import (
    ACTION,
    ACTION_IS_PAD,
    ACTION_PRED,
    ENV_STATE,
    ENV_STATE_START,
    LOGVAR,
    MU,
    QPOS,
    TASK_ID,
    TASK_LOGITS,
    TASK_PROBS,
    Z,
    image_key,
)
from maeact.modules.backbone import ImageBackbone, ImageTokens, StateTokens
from maeact.modules.config import ModelConfig
from maeact.modules.cvae import LatentProjection, PosteriorEncoder
from maeact.modules.embeddings import ExpertQueries, PositionalQueries
from maeact.modules.heads import SharedHead, TaskHeads
from maeact.modules.prototype import ObjectPrototype, TaskPrototype
from maeact.modules.tdmodule import PolicyModule
from maeact.modules.transformer import EncoderInputs, TransformerDecoder, TransformerEncoder

LATENT_TOKEN = ("latent", "token")
FEATURES = ("backbone", "features")
OBS_TOKENS, OBS_POS = ("tokens", "obs"), ("tokens", "obs_pos")
ENC_TOKENS, ENC_POS, MEMORY = ("encoder", "tokens"), ("encoder", "pos"), ("encoder", "memory")
QUERIES = "queries"
HIDDEN = ("decoder", "hidden")
IS_PAD_PRED = "is_pad_pred"


def build_policy(cfg: ModelConfig | Any) -> TensorDictSequential:
    """Build ACT / AE-ACT / MAE-ACT from ``cfg`` (a ``ModelConfig`` or an omegaconf config of one).

    Training reads ``"action"``, ``"action_is_pad"`` and ``"task_id"`` besides the observation; inference reads
    only the observation (z = 0, task from psi). Every intermediate key stays in the output for the losses.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from maeact.modules import ModelConfig, build_policy
        >>> cfg = ModelConfig(observation="state", env_state_dim=21, hidden_dim=32, ff_dim=64, chunk_size=10,
        ...                   num_tasks=2, queries="mixture", heads="task")
        >>> policy = build_policy(cfg).eval()
        >>> obs = TensorDict({"observation": {"qpos": torch.zeros(2, 14), "env_state": torch.zeros(2, 21)}}, [2])
        >>> out = policy(obs)
        >>> out["action_pred"].shape, out["task", "probs"].shape
        (torch.Size([2, 10, 14]), torch.Size([2, 2]))
    """
    if not isinstance(cfg, ModelConfig):
        from omegaconf import OmegaConf

        cfg = OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(ModelConfig), cfg))
    cfg.validate()
    dim = cfg.hidden_dim
    layer = {"dim": dim, "nheads": cfg.nheads, "ff_dim": cfg.ff_dim, "dropout": cfg.dropout}
    teacher = cfg.selection == "teacher"
    modules: list[PolicyModule] = []
    if cfg.observation == "images":
        cams = [image_key(cam) for cam in cfg.cameras]
        modules.append(PolicyModule(ImageBackbone(cfg.backbone.weights), cams, [FEATURES]))
        modules.append(PolicyModule(ImageTokens(dim), [FEATURES], [OBS_TOKENS, OBS_POS]))
    else:
        assert cfg.env_state_dim is not None  # validated
        modules.append(PolicyModule(StateTokens(cfg.env_state_dim, dim), [ENV_STATE], [OBS_TOKENS, OBS_POS]))
    posterior = PosteriorEncoder(
        cfg.qpos_dim, cfg.action_dim, cfg.chunk_size, cfg.latent_dim, num_layers=cfg.cvae_layers, **layer
    )
    modules += [
        PolicyModule(posterior, [QPOS, ACTION, ACTION_IS_PAD], [MU, LOGVAR, Z]),
        PolicyModule(LatentProjection(cfg.latent_dim, dim), [Z], [LATENT_TOKEN]),
        PolicyModule(
            EncoderInputs(cfg.qpos_dim, dim), [LATENT_TOKEN, QPOS, OBS_TOKENS, OBS_POS], [ENC_TOKENS, ENC_POS]
        ),
        PolicyModule(TransformerEncoder(cfg.enc_layers, **layer), [ENC_TOKENS, ENC_POS], [MEMORY]),
    ]
    if cfg.has_prototype and cfg.prototype_input != "memory":
        assert cfg.env_state_dim is not None  # validated: state-only
        prototype = ObjectPrototype(cfg.env_state_dim, dim, cfg.num_tasks)
        scene = ENV_STATE_START if cfg.prototype_input == "start" else ENV_STATE
        modules.append(PolicyModule(prototype, [scene], [TASK_LOGITS, TASK_PROBS]))
    elif cfg.has_prototype:
        prototype = TaskPrototype(dim, cfg.num_tasks, detach=cfg.prototype_detach)
        modules.append(PolicyModule(prototype, [MEMORY], [TASK_LOGITS, TASK_PROBS]))
    if cfg.queries == "positional":
        modules.append(PolicyModule(PositionalQueries(cfg.chunk_size, dim), [MEMORY], [QUERIES]))
    else:
        experts = ExpertQueries(cfg.num_tasks, cfg.chunk_size, dim, cfg.queries == "mixture", teacher)
        modules.append(PolicyModule(experts, [TASK_PROBS, TASK_ID], [QUERIES]))
    decoder = TransformerDecoder(cfg.decoder_layers, **layer)
    modules.append(PolicyModule(decoder, [MEMORY, ENC_POS, QUERIES], [HIDDEN]))
    if cfg.heads == "shared":
        modules.append(PolicyModule(SharedHead(dim, cfg.action_dim), [HIDDEN], [ACTION_PRED, IS_PAD_PRED]))
    else:
        heads = TaskHeads(dim, cfg.action_dim, cfg.num_tasks, teacher)
        modules.append(PolicyModule(heads, [HIDDEN, TASK_PROBS, TASK_ID], [ACTION_PRED, IS_PAD_PRED]))
    return TensorDictSequential(*modules)


def parameter_groups(policy: nn.Module, *, lr: float, backbone_lr: float) -> list[dict[str, Any]]:
    """Optimiser parameter groups: the image backbone at ``backbone_lr``, everything else at ``lr``.

    Only trainable parameters; empty groups (the state-only variant has no backbone) are left out. Each group
    carries a ``"name"`` for logging.

    Examples:
        >>> import torch
        >>> from maeact.modules import ModelConfig, build_policy, parameter_groups
        >>> policy = build_policy(ModelConfig(hidden_dim=32, ff_dim=64, chunk_size=10))
        >>> groups = parameter_groups(policy, lr=1e-5, backbone_lr=1e-5)
        >>> [(g["name"], sum(p.numel() for p in g["params"])) for g in groups]
        [('backbone', 11166912), ('rest', 103183)]
        >>> optimizer = torch.optim.AdamW(groups, weight_decay=1e-4)
    """
    backbone = {id(p) for m in policy.modules() if isinstance(m, ImageBackbone) for p in m.parameters()}
    trainable = [p for p in policy.parameters() if p.requires_grad]
    groups = [
        {"name": "backbone", "params": [p for p in trainable if id(p) in backbone], "lr": backbone_lr},
        {"name": "rest", "params": [p for p in trainable if id(p) not in backbone], "lr": lr},
    ]
    return [group for group in groups if group["params"]]
