"""A lockstep group: G episodes of one task and mode stepped together, one batched policy call per control step.

Each episode keeps its own env (its own physics), its own belief (the prototype's argmax, which picks its
statistics) and its own row of the executor's state: the temporal ensemble's ring buffer and the chunk queue
are per row already (`maeact.modules.executors`). A group with fewer than G real episodes (the last of a task
and mode) repeats its last episode's observation in the spare rows; their actions are thrown away, so every
call has the batch shape G. A group of one is an episode played alone (`RolloutWorker.run`), as evaluations
were before groups: G = 1 reproduces those reports exactly.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import torch
from tensordict import TensorDict, TensorDictBase

from maeact.evaluation.plan import EpisodeGroup
from maeact.evaluation.rollout import EpisodeResult, EpisodeTrace, RolloutWorker, start_td, worker
from maeact.keys import ACTION, ACTION_PRED, PROTOTYPE_PROBS, TASK_PROBS
from maeact.precision import images_channels_last


class GroupPolicy:
    """A `maeact.deploy.DeployedPolicy`'s network, executor and processor driven for ``n`` episodes at batch
    ``size`` (n <= size): observations in per episode, one processor call and one query for all, raw actions out
    per episode. The group's tensors stay on the policy's device from the processor's input to the raw actions:
    per control step one transfer in and one out for the whole group (the actions; with a prototype, its psi
    and beliefs too), never one per episode."""

    def __init__(self, deployed, n: int, size: int) -> None:
        self.deployed, self.n, self.size = deployed, n, size
        self.processor, self.tap = deployed.processor, deployed.tap
        self.beliefs = [0] * n
        self.starts: list[torch.Tensor | None] = [None] * n
        self.probs: torch.Tensor | None = None
        """psi of the last query for the real episodes, on the host (None without a prototype)."""

    def _batch(self, env_tds: list[TensorDictBase]) -> TensorDict:
        """The group's policy input in one processor call (resize and normalisation as one batch); the spare
        rows repeat the last episode's."""
        d, pad = self.deployed, self.size - self.n
        obs = [td["observation"] for td in env_tds]
        td = self.processor.observations_for([*obs, *[obs[-1]] * pad], d.env_task,
                                             [*self.beliefs, *[self.beliefs[-1]] * pad],
                                             [*self.starts, *[self.starts[-1]] * pad], d.device)  # fmt: skip
        return images_channels_last(td) if d.channels_last else td

    def _inputs(self, env_tds: list[TensorDictBase]) -> TensorDict:
        """The group's policy input; where it depends on the belief, it is made again with the beliefs the
        prototype then holds (as `DeployedPolicy.policy_input` does for one episode)."""
        td = self._batch(env_tds)
        if self.processor.needs_belief:
            with torch.no_grad():
                probs = self.tap.infer(td.clone())[TASK_PROBS]
            seen = probs[: self.n].argmax(-1).tolist()
            if seen != self.beliefs:
                self.beliefs = seen
                td = self._batch(env_tds)
        return td

    @torch.no_grad()
    def act(self, env_tds: list[TensorDictBase], *, first: bool) -> list[torch.Tensor]:
        """Raw 14-D joint targets of each episode for its current observation."""
        d = self.deployed
        if first:
            self.beliefs = [0] * self.n
            self.starts = [td["observation"].get("env_state", None) for td in env_tds]
            self.starts = [None if s is None else s.clone() for s in self.starts]
        if first or d.queries_next():
            td = self._inputs(env_tds)
        else:  # plays the chunks in hand: the observations are not read
            td = TensorDict({}, batch_size=[self.size], device=d.device)
        td["is_init"] = torch.full((self.size, 1), first, device=d.device)
        action = d.executor(td)[ACTION][: self.n]
        last = self.tap.last
        keys = [] if last is None else last.keys(include_nested=True)
        if TASK_PROBS in keys:
            self.beliefs = last[TASK_PROBS][: self.n].argmax(-1).tolist()
        key = PROTOTYPE_PROBS if PROTOTYPE_PROBS in keys else TASK_PROBS
        self.probs = last[key][: self.n].cpu() if key in keys else None
        task = torch.tensor(self.beliefs, device=action.device)
        return list(self.processor.unnormalize_action(action, task).cpu().unbind(0))

    def task_probs(self, i: int) -> torch.Tensor | None:
        """psi of the last query for episode ``i`` (None without a prototype)."""
        return None if self.probs is None else self.probs[i]

    def action_chunk(self, i: int) -> torch.Tensor | None:
        last = self.tap.last
        if last is None:
            return None
        return self.processor.action(last[ACTION_PRED][i : i + 1], self.beliefs[i])[0].cpu()


def play_group(
    group: EpisodeGroup, rollouts: RolloutWorker | None = None, check: Callable[[], None] | None = None
) -> list[EpisodeResult]:
    """The results of ``group``'s real episodes, in its order (in this process's worker by default). ``check``
    is called after every control step: it raises to abandon the group (a stop signal does not wait for a
    group of G episodes; the abandoned group is played again, whole, by the rerun)."""
    rollouts = rollouts or worker()
    if group.size == 1:
        return [rollouts.run(job, on_step=None if check is None else lambda env, td: check()) for job in group.jobs]
    from maeact.envs.aloha import RENDER_KEY

    first = group.jobs[0]
    deployed, tasks, cameras = rollouts.deploy(dataclasses.replace(first, record=False))  # the policy's cameras
    # only a recorded episode of a state-only policy renders a camera the policy does not read
    seen = [cameras or (("top",) if job.record and job.record_frames else ()) for job in group.jobs]
    envs = [rollouts.env(first.task, seen[k], first.render_size, first.shadows, first.multisample, first.max_steps,
                         slot=k) for k in range(len(group.jobs))]  # fmt: skip
    policy = GroupPolicy(deployed, len(group.jobs), group.size)
    tds = [env.reset(start_td(job)) for env, job in zip(envs, group.jobs, strict=True)]
    traces = [EpisodeTrace(job, tasks, seen[k]) for k, job in enumerate(group.jobs)]
    for t in range(envs[0].max_steps):
        actions = policy.act(tds, first=t == 0)
        reads = deployed.queries_next()
        for i, (env, trace) in enumerate(zip(envs, traces, strict=True)):
            probs = trace.believe(policy.task_probs(i))
            td = tds[i]
            td["action"] = actions[i]
            td[RENDER_KEY] = torch.tensor(trace.job.record or reads)
            td = env.step(td)
            trace.step(td, actions[i], probs, lambda i=i: policy.action_chunk(i))
            tds[i] = td["next"]
        if check is not None:
            check()
    return [trace.result() for trace in traces]
