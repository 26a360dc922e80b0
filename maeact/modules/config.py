"""Model configuration: every architectural choice of ACT / AE-ACT / MAE-ACT as data.

A plain dataclass so that ``OmegaConf.structured(ModelConfig)`` can type-check recipes and overrides;
``OmegaConf.to_object`` then builds the dataclass, and ``__post_init__`` validates it.
The rows of the paper's ablation (Table 3) differ only in ``num_tasks``, ``queries`` and ``heads``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

OBSERVATIONS = ("images", "state")
QUERIES = ("positional", "expert", "mixture")
HEADS = ("shared", "task")
SELECTIONS = ("prototype", "teacher")
PROTOTYPE_INPUTS = ("memory", "objects", "start")
BACKBONES = ("resnet18",)

ACT_ENSEMBLE_K = 0.01
"""ACT's temporal-ensemble weight: w_i = exp(-k i) over the predictions for a step, i = 0 the oldest. At 0.01 the
100 predictions of a C = 100 chunk weigh 1 to 0.37: nearly a plain average. A negative k favours the newest.
(Here, with no torch to import, so that reports and figures can name it.)"""


@dataclass
class BackboneConfig:
    """Image feature extractor (used when ``observation == "images"``)."""

    name: str = "resnet18"
    """torchvision architecture; only ``resnet18`` (ACT's) is supported. Batch-norm is always frozen."""
    weights: str | None = None
    """Path to a local ``.pth`` holding a torchvision resnet18 ``state_dict`` (ImageNet weights);
    ``None`` means random initialisation (nothing is ever downloaded)."""


@dataclass
class ModelConfig:
    """Architecture of the policy. Defaults are ACT's, except ``decoder_layers`` (see below).

    Examples:
        >>> from omegaconf import OmegaConf
        >>> from maeact.modules import ModelConfig
        >>> recipe = {"queries": "mixture", "heads": "task", "num_tasks": 2}
        >>> cfg = OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(ModelConfig), recipe))
        >>> cfg.has_prototype, cfg.hidden_dim
        (True, 512)
        >>> ModelConfig(queries="moe")
        Traceback (most recent call last):
        ...
        ValueError: model.queries must be one of positional|expert|mixture, got 'moe'
    """

    observation: str = "images"
    """Observation tokens: ``images`` (ResNet feature map per camera) or ``state`` (object state vector)."""
    cameras: list[str] = field(default_factory=lambda: ["top"])
    """Camera names read from ``("observation", "images", <cam>)``; all share one backbone."""
    hidden_dim: int = 512
    """Transformer width D (features per token)."""
    ff_dim: int = 3200
    """Width of the feed-forward block inside every transformer layer."""
    nheads: int = 8
    """Attention heads per layer; must divide ``hidden_dim``."""
    enc_layers: int = 4
    """Layers of the transformer encoder over [latent, qpos, observation tokens]."""
    cvae_layers: int = 4
    """Layers of the CVAE posterior encoder q(z | a, j) (Eq. 2)."""
    decoder_layers: int = 1
    """Transformer decoder layers. 1 by default: the reference built 7 but used only the first layer's output,
    so one layer is functionally the same model; 7 builds the reference-sized model (83,923,087 parameters)."""
    chunk_size: int = 100
    """Action chunk length C (decoder queries, actions predicted per call)."""
    latent_dim: int = 32
    """Size of the CVAE style variable z."""
    dropout: float = 0.1
    """Dropout probability in every transformer layer."""
    qpos_dim: int = 14
    """Joint-state size (two arms x [6 joints, 1 gripper])."""
    action_dim: int = 14
    """Action size (absolute joint targets, same layout as qpos)."""
    env_state_dim: int | None = None
    """Object-state size for ``observation == "state"`` (e.g. 21 for cube 7 | peg 7 | socket 7); unused for images."""
    num_tasks: int = 1
    """Number of tasks N the prototype classifies and the expert embeddings / task heads are indexed by."""
    queries: str = "positional"
    """Decoder queries: ``positional`` (ACT's learned query embedding), ``expert`` (AE: phi of argmax psi,
    Eq. 10-11) or ``mixture`` (MAE: sum_i psi_i phi_i, Eq. 12-13)."""
    heads: str = "shared"
    """Action head: ``shared`` (one Linear, ACT) or ``task`` (one Linear per task, chosen by argmax psi, Eq. 14)."""
    selection: str = "prototype"
    """Which task drives expert selection and task heads in training: ``prototype`` (argmax psi, the paper's way)
    or ``teacher`` (the ``task_id`` label). Inference always uses the prototype."""
    prototype: bool | None = None
    """The task prototype psi: ``null`` = built exactly when something reads the task (expert queries or task
    heads); ``true`` = built on an ACT as well, as an auxiliary task classifier nothing else reads: its
    cross-entropy (Eq. 16) trains the shared encoder to carry the task, MAE-ACT's prototype loss without its
    expert queries (an ablation that splits the two); ``false`` = never (an error where something reads it)."""
    prototype_detach: bool = False
    """Stop the prototype cross-entropy's gradient at psi's input: ``false`` (the paper's Eq. 16, the CE also
    trains the shared encoder) or ``true`` (psi's Linear learns from a detached copy of the encoder memory, so
    only the action losses shape the encoder; an ablation for the six-task finding that the CE on the encoder
    costs unified ACT its cube grasps)."""
    prototype_input: str = "memory"
    """What psi reads: ``memory`` (the mean-pooled encoder memory, the paper's Eq. 8), ``objects`` (state-only:
    the normalised object state, with presence flags where ``data.presence_flags``, through its own two-layer MLP,
    so it never touches the encoder; an ablation for the six-task finding that a detached psi names the task from
    the arms' motion) or ``start`` (the same MLP on the object state of the episode's FIRST observation: one belief
    per episode, fixed before an arm moves; for the finding that the current object state cannot tell transfer
    cube from its mirror once the cube is handed over at the centre)."""
    backbone: BackboneConfig = field(default_factory=BackboneConfig)
    """Image backbone settings."""

    def __post_init__(self) -> None:
        self.validate()

    @property
    def reads_task(self) -> bool:
        """Something in the decoder is chosen by the task: expert queries (Eq. 10-13) or task heads (Eq. 14)."""
        return self.queries != "positional" or self.heads == "task"

    @property
    def has_prototype(self) -> bool:
        """The task prototype psi exists whenever something needs a task (Eq. 8), or ``prototype`` asks for it."""
        return self.reads_task or bool(self.prototype)

    def validate(self) -> None:
        """Raise a one-line ``ValueError`` naming the first invalid field and what it accepts."""
        _one_of("observation", self.observation, OBSERVATIONS)
        _one_of("queries", self.queries, QUERIES)
        _one_of("heads", self.heads, HEADS)
        _one_of("selection", self.selection, SELECTIONS)
        if self.prototype_detach and not self.has_prototype:
            raise ValueError(
                "model.prototype_detach=true, but this model has no task prototype: set model.prototype=true or use "
                "expert queries / task heads, or leave model.prototype_detach false"
            )
        _one_of("prototype_input", self.prototype_input, PROTOTYPE_INPUTS)
        if self.prototype_input != "memory" and self.observation != "state":
            raise ValueError(
                f"model.prototype_input={self.prototype_input} reads the object state, which an image policy does "
                "not have: use model.observation=state or leave model.prototype_input=memory"
            )
        if self.prototype_input != "memory" and self.prototype_detach:
            raise ValueError(
                f"model.prototype_detach=true applies to the memory input; the {self.prototype_input} input never "
                "touches the encoder: leave model.prototype_detach false"
            )
        if self.prototype is False and self.reads_task:
            raise ValueError(
                f"model.prototype=false, but model.queries={self.queries} / model.heads={self.heads} read the task "
                "the prototype names: leave model.prototype unset (null) or use positional queries and a shared head"
            )
        _one_of("backbone.name", self.backbone.name, BACKBONES)
        for name in (
            "hidden_dim",
            "ff_dim",
            "nheads",
            "enc_layers",
            "cvae_layers",
            "decoder_layers",
            "chunk_size",
            "latent_dim",
            "qpos_dim",
            "action_dim",
            "num_tasks",
        ):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise ValueError(f"model.{name} must be a positive integer, got {value!r}")
        if self.hidden_dim % self.nheads:
            raise ValueError(
                f"model.hidden_dim must be divisible by model.nheads, got {self.hidden_dim} and {self.nheads}"
            )
        if self.hidden_dim % 4:
            raise ValueError(f"model.hidden_dim must be a multiple of 4 (2-D sine positions), got {self.hidden_dim}")
        if not 0.0 <= self.dropout < 1.0:
            raise ValueError(f"model.dropout must be in [0, 1), got {self.dropout!r}")
        if self.observation == "images" and not self.cameras:
            raise ValueError("model.cameras must name at least one camera when model.observation is images")
        if self.observation == "images" and len(set(self.cameras)) != len(self.cameras):
            raise ValueError(f"model.cameras must not repeat a camera, got {list(self.cameras)}")
        if self.observation == "state" and (self.env_state_dim is None or self.env_state_dim < 1):
            raise ValueError(
                f"model.env_state_dim must be a positive integer when model.observation is state, "
                f"got {self.env_state_dim!r}"
            )


def _one_of(name: str, value: object, allowed: tuple[str, ...]) -> None:
    if value not in allowed:
        raise ValueError(f"model.{name} must be one of {'|'.join(allowed)}, got {value!r}")
