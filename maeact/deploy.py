"""A trained policy on the robot (or the sim): raw env observations in, raw joint targets out.

Every conversion is the checkpoint's :class:`~maeact.processor.PolicyProcessor`; this class only drives it:
it keeps the task the policy believes it runs (the prototype's argmax of the last query), which picks per-task
statistics, and executes chunks (chunk by chunk, or with the temporal ensemble). The policy never sees a task
label (except under the task oracle, an evaluation diagnostic).
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModuleBase

from maeact.config import RecipeConfig
from maeact.keys import ACTION, ACTION_PRED, PROTOTYPE_PROBS, TASK_PROBS
from maeact.modules.executors import ACT_ENSEMBLE_K, ChunkExecutor, TemporalEnsemble
from maeact.modules.oracle import with_task_oracle
from maeact.precision import images_channels_last
from maeact.processor import PolicyProcessor


class PolicyTap(TensorDictModuleBase):
    """Forwards to the policy (under bf16 autocast when ``amp``) and keeps its last outputs (predicted chunk, task
    probabilities) for logging. Outputs leave in fp32 whatever the autocast, so the executors' running sums and
    the processor's un-normalisation never see bf16."""

    def __init__(self, policy: TensorDictModuleBase, *, amp: bool = False):
        super().__init__()
        self.policy = policy
        self.amp = amp
        self.device_type = next(policy.parameters()).device.type
        self.in_keys = list(policy.in_keys)
        self.out_keys = list(policy.out_keys)
        self.last: TensorDictBase | None = None

    def infer(self, td: TensorDictBase) -> TensorDictBase:
        """The policy's outputs (fp32) without keeping them: a look that is not an executed query."""
        if not self.amp:
            return self.policy(td)
        with torch.autocast(self.device_type, dtype=torch.bfloat16):
            out = self.policy(td)
        return out.apply(lambda x: x.float() if x.dtype == torch.bfloat16 else x)

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        out = self.infer(td)
        keep = [k for k in (ACTION_PRED, TASK_PROBS, PROTOTYPE_PROBS) if k in out.keys(include_nested=True)]
        self.last = out.select(*keep).clone()
        return out


class DeployedPolicy:
    """Executes a checkpointed policy in one env of task `env_task` (batch of 1 env).

    Args:
        policy, recipe, processor: from `maeact.checkpoint.load_policy`.
        env_task: the task of the env it runs in (sets where its objects go in the state vector only).
        temporal_ensemble: ACT's temporal ensemble (query every step) instead of chunk-by-chunk execution.
        ensemble_k: the ensemble's weight exp(-k i) of its i-th oldest prediction (ACT's 0.01; negative
            favours the newest).
        execute_steps: without the ensemble, steps of each chunk played before the next query (None: all C).
        amp: bf16 autocast around the network (outputs stay fp32).
        channels_last: feed images channels-last (give a policy already converted with
            ``policy.to(memory_format=torch.channels_last)``; `maeact.evaluation` does).
        task_oracle: a diagnostic, never a deployment: the index of the true task, which then routes the
            decoder instead of the prototype's belief (`maeact.modules.oracle`); :meth:`task_probs` stays psi's.
    """

    def __init__(
        self,
        policy,
        recipe: RecipeConfig,
        processor: PolicyProcessor,
        env_task: str,
        *,
        temporal_ensemble: bool,
        ensemble_k: float = ACT_ENSEMBLE_K,
        execute_steps: int | None = None,
        amp: bool = False,
        channels_last: bool = False,
        task_oracle: int | None = None,
    ):
        self.recipe, self.processor = recipe, processor
        self.policy = policy if task_oracle is None else with_task_oracle(policy, task_oracle)
        self.tap = PolicyTap(self.policy, amp=amp)
        self.channels_last = channels_last
        if temporal_ensemble:
            self.executor = TemporalEnsemble(self.tap, k=ensemble_k)
        else:
            self.executor = ChunkExecutor(self.tap, execute_steps)
        self.env_task = env_task
        self.device = next(policy.parameters()).device
        self.belief = 0
        self.start_state: torch.Tensor | None = None
        """The env's object state at the episode's first step (the start scene ``prototype_input=start`` reads)."""

    def reset(self) -> None:
        self.executor.reset()
        self.belief = 0
        self.start_state = None

    def policy_input(self, env_td: TensorDictBase) -> TensorDict:
        """[1]-batched policy observation from an (unbatched) env tensordict, for the current belief.

        Where the input depends on the believed task (per-task qpos statistics), the policy first looks with its
        current belief; if its prototype then believes another task, the observation is made again with that
        one (one extra forward pass, outside the executor's state).
        """
        td = self._observation(env_td)
        if self.processor.needs_belief:
            with torch.no_grad():
                probs = self.tap.infer(td.clone())[TASK_PROBS]  # the same precision as the query
            seen = int(probs[0].argmax())
            if seen != self.belief:
                self.belief = seen
                td = self._observation(env_td)
        return td

    def _observation(self, env_td: TensorDictBase) -> TensorDict:
        obs = env_td["observation"]
        td = self.processor.observation_for(obs, self.env_task, self.belief, self.start_state).to(self.device)
        return images_channels_last(td) if self.channels_last else td

    @torch.no_grad()
    def act(self, env_td: TensorDictBase, *, first: bool) -> torch.Tensor:
        """Raw 14-D joint targets for the current observation."""
        if first:
            self.belief = 0
            observation = env_td["observation"]
            self.start_state = observation["env_state"].clone() if "env_state" in observation else None
        if first or self.queries_next():
            td = self.policy_input(env_td)
        else:  # plays the chunk in hand: the observation (images maybe not rendered) is not read
            td = TensorDict({}, batch_size=[1], device=self.device)
        td["is_init"] = torch.tensor([[first]], device=self.device)
        action = self.executor(td)[ACTION]  # [1, 14] normalised
        self.belief = self.believed_task()
        return self.processor.action(action, self.belief)[0].cpu()

    def queries_next(self) -> bool:
        """Whether the next :meth:`act` queries the network, so reads the observation: every step with the
        temporal ensemble, once a chunk is played out without it (an episode's first step always does)."""
        return self.executor.queries_next()

    def believed_task(self) -> int:
        """argmax psi of the last query (the current belief without a prototype; the oracle's task with one)."""
        last = self.tap.last
        if last is None or TASK_PROBS not in last.keys(include_nested=True):
            return self.belief
        return int(last[TASK_PROBS][0].argmax())

    def task_probs(self) -> torch.Tensor | None:
        """psi of the last query: what the prototype believed (under a task oracle too), None without one."""
        last = self.tap.last
        keys = [] if last is None else last.keys(include_nested=True)
        key = PROTOTYPE_PROBS if PROTOTYPE_PROBS in keys else TASK_PROBS
        return last[key][0].cpu() if key in keys else None

    def action_chunk(self) -> torch.Tensor | None:
        """The last predicted chunk, un-normalised: [C, 14]."""
        last = self.tap.last
        if last is None:
            return None
        return self.processor.action(last[ACTION_PRED], self.believed_task())[0].cpu()
