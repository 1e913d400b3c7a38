"""rsl-rl's PPO with an update that never waits for the device (``[ppo] device_schedule = true``, the default).

rsl-rl's ``PPO.update`` reads the device back to the host several times per minibatch: the adaptive schedule
compares the KL on the host (``if kl_mean > ...``; under ``torchrun`` also ``lr_tensor.item()`` after the
broadcast) and each loss is summed with ``.item()``. On a GPU every read waits for all queued kernels, so the
update runs at the speed of kernel launches and round trips. :class:`DevicePPO` computes the same numbers:

- the learning rate lives in a 0-dim float64 device tensor; the schedule's branches are ``torch.where`` on it,
  with rsl-rl's constants (x or / 1.5, clamped to [1e-5, 1e-2]) in the same float64 arithmetic as rsl-rl's
  Python floats. Under ``torchrun`` the KL is all-reduced and rank 0's rate broadcast, as tensors;
- Adam reads a float32 copy of it as a tensor ``lr`` (fused Adam where torch has it for the device: one kernel
  for all parameters instead of a few per parameter);
- the losses of each minibatch stay on the device; one read per update brings them and the learning rate back.

On a CUDA device (``[ppo] cuda_graph = true``, the default) one minibatch step, from the gather of the minibatch to
Adam's step, is captured once as a CUDA graph and replayed per minibatch (:meth:`DevicePPO.graphed` says when):
about a hundred kernel launches become one. The numbers stay those of the eager update.

Everything else is rsl-rl's: models, storage, minibatches, losses, clipping, normalizer updates. Checkpoints stay
rsl-rl's: ``save`` writes the optimizer state as a stock ``torch.optim.Adam`` holds it (a float ``lr``, steps on
the CPU, no fused flag) and ``load`` takes either kind, so checkpoints of either update load in the other.
RND and symmetry augmentation are not supported here (this project uses neither): use the stock update.
"""

from __future__ import annotations

from typing import Any

import torch
from rsl_rl.algorithms import PPO
from rsl_rl.storage import RolloutStorage
from tensordict import TensorDict
from torch import nn

LEARNING_RATE_MIN = 1e-5
"""rsl-rl's lower bound of the adaptive learning rate [1/update]."""
LEARNING_RATE_MAX = 1e-2
"""rsl-rl's upper bound of the adaptive learning rate [1/update]."""
LEARNING_RATE_FACTOR = 1.5
"""rsl-rl's factor by which the adaptive schedule lowers or raises the learning rate."""

_ADAM_KINDS = (torch.optim.Adam, torch.optim.AdamW)


def fused_adam_supported(device: str | torch.device) -> bool:
    """Whether this torch has fused Adam for float32 parameters on ``device`` (CUDA, and the CPU since torch 2.4)."""
    try:
        probe = nn.Parameter(torch.zeros(1, device=device))
        probe.grad = torch.zeros(1, device=device)
        torch.optim.Adam([probe], lr=torch.tensor(1e-3, device=device), fused=True).step()
    except (RuntimeError, ValueError, TypeError):
        return False
    return True


def stock_optimizer_state(state_dict: dict[str, Any], learning_rate: float) -> dict[str, Any]:
    """``state_dict`` of an Adam as a stock ``torch.optim.Adam`` holds it: ``lr`` a float [1/update], no fused or
    capturable flag, every ``step`` a float32 CPU tensor. A new dict; the tensors of ``state_dict`` are shared."""
    groups = [
        {**g, "lr": learning_rate, "fused": None, "foreach": None, "capturable": False}
        for g in state_dict["param_groups"]
    ]
    state = {
        key: {name: (value.detach().to("cpu", torch.float32) if name == "step" else value) for name, value in s.items()}
        for key, s in state_dict["state"].items()
    }
    return {**state_dict, "state": state, "param_groups": groups}


class DevicePPO(PPO):
    """rsl-rl's ``PPO`` whose ``update`` keeps the adaptive schedule and the loss sums on the device.

    Same constructor as rsl-rl's, and ``cuda_graph`` (replay the minibatch step as a CUDA graph where it applies);
    the optimizer must be ``adam`` or ``adamw``. ``learning_rate`` reads as a float (the rate after the last update)
    and writing it sets the device tensor the optimizer reads.

    The graphed update reads the rollout through static buffers: ``_perm`` (the update's permutation, drawn as
    rsl-rl's generator draws it), ``_step`` (the minibatch counter on the device, from which the graph slices its
    indices and picks its row of ``_rows``, the losses). An update whose bound tensors (storage, parameters,
    gradients, Adam's state, normalizers) or settings differ from the graph's runs eagerly through the same step
    (the warm-up torch asks for before a capture); the next update captures. So the first update is eager, the
    second captures and replays, and so does the first after a ``load`` (which replaces Adam's state tensors).
    """

    optimizer: torch.optim.Optimizer  # rsl-rl's attribute, untyped there

    def __init__(self, *args: Any, cuda_graph: bool = True, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        if self.rnd is not None or self.symmetry is not None:
            raise ValueError("DevicePPO supports neither RND nor symmetry: set [ppo] device_schedule = false")
        stock = self.optimizer
        kind: Any = type(stock)  # Adam or AdamW, checked here
        if kind not in _ADAM_KINDS:
            raise ValueError(
                f"DevicePPO needs the adam or adamw optimizer, got {type(stock).__name__}: "
                "set [ppo] device_schedule = false"
            )
        self._lr64 = torch.tensor(self._learning_rate, dtype=torch.float64, device=self.device)
        """The learning rate the schedule updates [1/update], in rsl-rl's float64 arithmetic."""
        self._lr = torch.tensor(self._learning_rate, dtype=torch.float32, device=self.device)
        """Its float32 copy, Adam's tensor ``lr`` (fused Adam reads a float32 rate)."""
        self.fused = fused_adam_supported(self.device)
        """Whether Adam runs fused; else torch's single-tensor Adam (its foreach form takes no tensor ``lr``)."""
        params = [p for group in stock.param_groups for p in group["params"]]
        options = {k: stock.defaults[k] for k in ("betas", "eps", "weight_decay", "amsgrad", "maximize")}
        if kind is torch.optim.Adam:  # AdamW's own constructor takes no such argument
            options["decoupled_weight_decay"] = stock.defaults["decoupled_weight_decay"]
        foreach = None if self.fused else False
        self.optimizer = kind(params, lr=self._lr, **options, fused=self.fused or None, foreach=foreach)
        self.cuda_graph = cuda_graph
        """Whether the update may replay its minibatch step as a CUDA graph (where :attr:`graphed`)."""
        self._graph: torch.cuda.CUDAGraph | None = None
        self._graph_bindings: tuple | None = None
        """What the graph was captured on (:meth:`_bindings`)."""
        self._warm_bindings: tuple | None = None
        """What the last eager (warm-up) update ran on: equal at the next update, that update captures."""
        self._stream: torch.cuda.Stream | None = None
        self._perm = self._step = self._rows = self._advantages = torch.empty(0)

    @property
    def learning_rate(self) -> float:
        """The learning rate after the last update, or as last written [1/update]."""
        return self._learning_rate

    @learning_rate.setter
    def learning_rate(self, value: float) -> None:
        self._learning_rate = float(value)
        if "_lr64" in self.__dict__:  # rsl-rl's constructor writes it before the tensors exist
            self._lr64.fill_(self._learning_rate)
            self._lr.copy_(self._lr64)
            self._install_learning_rate()

    def _install_learning_rate(self) -> None:
        for group in self.optimizer.param_groups:
            group["lr"] = self._lr

    def _adopt_written_learning_rate(self) -> None:
        """A float written into a param group directly (rsl-rl's habit) becomes the learning rate."""
        for group in self.optimizer.param_groups:
            if group["lr"] is not self._lr:
                self.learning_rate = float(group["lr"])
                return

    def _adapt_learning_rate(self, kl_mean: torch.Tensor) -> None:
        """rsl-rl's adaptive schedule on the device: lower the rate when the KL passes twice ``desired_kl``, raise it
        when it is below half (and positive); the rate stays in [1e-5, 1e-2]."""
        assert self.desired_kl is not None
        with torch.no_grad():
            if self.gpu_global_rank == 0:
                lr = self._lr64
                lower = torch.clamp(lr / LEARNING_RATE_FACTOR, min=LEARNING_RATE_MIN)
                raise_ = torch.clamp(lr * LEARNING_RATE_FACTOR, max=LEARNING_RATE_MAX)
                up = (kl_mean < self.desired_kl / 2.0) & (kl_mean > 0.0)
                lr.copy_(torch.where(kl_mean > self.desired_kl * 2.0, lower, torch.where(up, raise_, lr)))
            if self.is_multi_gpu:
                torch.distributed.broadcast(self._lr64, src=0)
            self._lr.copy_(self._lr64)

    @property
    def graphed(self) -> bool:
        """Whether the next update replays a CUDA graph: ``cuda_graph`` on a CUDA device with fused Adam, one
        process, feedforward uncompiled models in full precision, and minibatches of one size (a graph has fixed
        shapes). Else the eager update, as on the CPU."""
        storage = self.storage
        return (
            self.cuda_graph
            and torch.device(self.device).type == "cuda"
            and self.fused
            and not self.is_multi_gpu
            and not (self.actor.is_recurrent or self.critic.is_recurrent)
            and not self.use_mixed_precision
            and self.actor is self._raw_actor
            and self.critic is self._raw_critic
            and storage.num_envs * storage.num_transitions_per_env % self.num_mini_batches == 0
        )

    def update(self) -> dict[str, float]:
        """rsl-rl's ``PPO.update`` (epochs x minibatches of the stored rollout; mean losses), read back once."""
        self._adopt_written_learning_rate()
        if self.graphed:
            rows = self._graphed_minibatches()
            self._update_normalization_in_place()
        else:
            rows = self._eager_minibatches()
            obs = self.storage.observations.flatten(0, 1)
            self.actor.update_normalization(obs)
            self.critic.update_normalization(obs)

        # The one read of the update; the sums run in Python floats in rsl-rl's order, as rsl-rl's do.
        *losses, learning_rate = torch.cat((rows.double().flatten(), self._lr64.reshape(1))).tolist()
        self._learning_rate = learning_rate
        sums = [0.0, 0.0, 0.0]
        for i, value in enumerate(losses):
            sums[i % 3] += value
        num_updates = self.num_learning_epochs * self.num_mini_batches
        self.storage.clear()
        return {"value": sums[0] / num_updates, "surrogate": sums[1] / num_updates, "entropy": sums[2] / num_updates}

    def _eager_minibatches(self) -> torch.Tensor:
        """The minibatch steps of rsl-rl's generator; their losses, one (value, surrogate, entropy) row each."""
        if self.actor.is_recurrent or self.critic.is_recurrent:
            generator = self.storage.recurrent_mini_batch_generator(self.num_mini_batches, self.num_learning_epochs)
        else:
            generator = self.storage.mini_batch_generator(self.num_mini_batches, self.num_learning_epochs)
        return torch.stack([self._minibatch_step(batch, set_to_none=True) for batch in generator])

    def _minibatch_step(self, batch: Any, set_to_none: bool) -> torch.Tensor:
        """rsl-rl's step on one minibatch (losses, the schedule, backward, clipping, Adam); its losses as a row."""
        if self.normalize_advantage_per_mini_batch and batch.advantages.numel() > 1:
            with torch.no_grad():
                batch.advantages = (batch.advantages - batch.advantages.mean()) / (batch.advantages.std() + 1e-8)
        with torch.amp.autocast(
            device_type=torch.device(self.device).type, enabled=self.use_mixed_precision, dtype=torch.bfloat16
        ):
            self._update_actor_distribution(batch)
            actions_log_prob = self.actor.get_output_log_prob(batch.actions)
            values = self.critic(batch.observations, masks=batch.masks, hidden_state=batch.hidden_states[1])
            distribution_params = self.actor.output_distribution_params
            entropy_mean = self.actor.output_entropy.mean()

            if self.desired_kl is not None and self.schedule == "adaptive":
                with torch.inference_mode():
                    kl = self.actor.get_kl_divergence(batch.old_distribution_params, distribution_params)
                    kl_mean = torch.mean(kl)
                    if self.is_multi_gpu:
                        torch.distributed.all_reduce(kl_mean, op=torch.distributed.ReduceOp.SUM)
                        kl_mean /= self.gpu_world_size
                self._adapt_learning_rate(kl_mean)

            advantages = batch.advantages.squeeze(-1)
            ratio = torch.exp(actions_log_prob - batch.old_actions_log_prob.squeeze(-1))
            surrogate = -advantages * ratio
            surrogate_clipped = -advantages * torch.clamp(ratio, 1.0 - self.clip_param, 1.0 + self.clip_param)
            surrogate_loss = torch.max(surrogate, surrogate_clipped).mean()

            if self.use_clipped_value_loss:
                value_clipped = batch.values + (values - batch.values).clamp(-self.clip_param, self.clip_param)
                value_losses = (values - batch.returns).pow(2)
                value_losses_clipped = (value_clipped - batch.returns).pow(2)
                value_loss = torch.max(value_losses, value_losses_clipped).mean()
            else:
                value_loss = (batch.returns - values).pow(2).mean()

            loss = surrogate_loss + self.value_loss_coef * value_loss - self.entropy_coef * entropy_mean

        self.optimizer.zero_grad(set_to_none=set_to_none)
        loss.backward()
        if self.is_multi_gpu:
            self.reduce_parameters()
        nn.utils.clip_grad_norm_(self.actor.parameters(), self.max_grad_norm)
        nn.utils.clip_grad_norm_(self.critic.parameters(), self.max_grad_norm)
        self.optimizer.step()
        return torch.stack([x.detach().float() for x in (value_loss, surrogate_loss, entropy_mean)])

    def _graphed_minibatches(self) -> torch.Tensor:
        """The minibatch steps as replays of one captured step (eager where not captured yet); the losses' rows.

        Everything runs on a side stream (torch's rule for capturing a whole training step, and the eager
        warm-up must run where the capture does), ordered after and before the caller's stream."""
        storage, num_updates = self.storage, self.num_learning_epochs * self.num_mini_batches
        batch_size = storage.num_envs * storage.num_transitions_per_env
        if self._rows.shape[0] != num_updates or self._perm.numel() != batch_size:
            self._perm = torch.empty(batch_size, dtype=torch.long, device=self.device)
            self._step = torch.zeros(1, dtype=torch.long, device=self.device)
            self._rows = torch.zeros(num_updates, 3, device=self.device)
            self._graph = self._warm_bindings = None
        if self._stream is None:
            self._stream = torch.cuda.Stream(device=self.device)
        caller = torch.cuda.current_stream(self.device)
        self._stream.wait_stream(caller)
        with torch.cuda.stream(self._stream):
            self._keep_advantages_in_place()
            # rsl-rl's generator's one draw, from the same generator: eager and graph see the same minibatches
            torch.randperm(batch_size, out=self._perm)
            self._step.zero_()
            bindings = self._bindings()
            if self._graph is not None and bindings != self._graph_bindings:
                self._graph = None  # its tensors moved (a load, a new storage): warm up and capture again
            if self._graph is None and bindings == self._warm_bindings:
                self._graph, self._graph_bindings = self._capture(), bindings
            if self._graph is None:
                for _ in range(num_updates):
                    self._graph_step()
                self._warm_bindings = self._bindings()  # now with the gradients and Adam's state allocated
            else:
                for _ in range(num_updates):
                    self._graph.replay()
        caller.wait_stream(self._stream)
        return self._rows

    def _keep_advantages_in_place(self) -> None:
        """rsl-rl's ``compute_returns`` assigns a new advantages tensor at every rollout (``returns - values``, then
        normalized), whose address the caching allocator need not repeat: copy it into one kept tensor, so that
        the graph's binding holds from update to update."""
        storage = self.storage
        assert storage.advantages is not None  # compute_returns ran
        if self._advantages.shape != storage.advantages.shape:
            self._advantages = torch.empty_like(storage.advantages)
        if storage.advantages is not self._advantages:
            self._advantages.copy_(storage.advantages)
            storage.advantages = self._advantages

    def _graph_step(self) -> None:
        """The captured step: minibatch ``_step % num_mini_batches`` of ``_perm`` (rsl-rl's slices of its
        permutation), its step, its losses into row ``_step`` of ``_rows``; then ``_step`` counts on. Gradients are
        zeroed, not freed, so their buffers stay the graph's."""
        storage, parts = self.storage, self.num_mini_batches
        index = self._perm.view(parts, -1).index_select(0, torch.remainder(self._step, parts)).view(-1)

        def gather(tensor: torch.Tensor) -> torch.Tensor:
            return tensor.flatten(0, 1).index_select(0, index)

        observations = {key: gather(value) for key, value in storage.observations.items()}
        assert storage.distribution_params is not None  # set by the rollout's first transition
        batch = RolloutStorage.Batch(
            observations=TensorDict(observations, batch_size=[index.numel()]),
            actions=gather(storage.actions),
            values=gather(storage.values),
            advantages=gather(storage.advantages),
            returns=gather(storage.returns),
            old_actions_log_prob=gather(storage.actions_log_prob),
            old_distribution_params=tuple(gather(p) for p in storage.distribution_params),
        )
        row = self._minibatch_step(batch, set_to_none=False)
        self._rows.index_copy_(0, self._step, row.unsqueeze(0))
        self._step += 1

    def _capture(self) -> torch.cuda.CUDAGraph:
        """One :meth:`_graph_step` captured (not run: the replays run it). Adam's ``capturable`` flag only for the
        capture: torch checks it there, the fused kernel ignores it, and left on it warns in eager steps."""
        graph = torch.cuda.CUDAGraph()
        groups = self.optimizer.param_groups
        flags = [g["capturable"] for g in groups]
        for group in groups:
            group["capturable"] = True
        try:
            with torch.cuda.graph(graph, stream=self._stream):
                self._graph_step()
        finally:
            for group, flag in zip(groups, flags, strict=True):
                group["capturable"] = flag
        return graph

    def _bindings(self) -> tuple:
        """What a captured step depends on: the addresses and shapes of the tensors it reads and writes, and the
        settings it bakes in (coefficients, Adam's options). A graph replays only while these are unchanged."""
        storage, groups = self.storage, self.optimizer.param_groups
        params = [p for g in groups for p in g["params"]]
        tensors = [
            *storage.observations.values(),
            storage.actions,
            storage.values,
            storage.advantages,
            storage.returns,
            storage.actions_log_prob,
            *(storage.distribution_params or ()),
            *params,
            *(p.grad for p in params),
            *(t for s in self.optimizer.state.values() for t in s.values() if isinstance(t, torch.Tensor)),
            *self.actor.buffers(),
            *self.critic.buffers(),
            self._lr,
            self._lr64,
        ]
        addresses = tuple(None if t is None else (t.data_ptr(), tuple(t.shape)) for t in tensors)
        settings = (
            self.num_learning_epochs,
            self.num_mini_batches,
            self.clip_param,
            self.value_loss_coef,
            self.entropy_coef,
            self.max_grad_norm,
            self.use_clipped_value_loss,
            self.schedule,
            self.desired_kl,
            self.normalize_advantage_per_mini_batch,
        )
        options = tuple(tuple((k, v) for k, v in g.items() if k not in ("params", "lr")) for g in groups)
        return addresses, settings, options

    def _update_normalization_in_place(self) -> None:
        """rsl-rl's normalizer updates, each buffer kept in its memory: rsl-rl assigns a new ``_std`` tensor, and
        the graph reads the old address."""
        obs = self.storage.observations.flatten(0, 1)
        for model in (self.actor, self.critic):
            before = {name: buffer for name, buffer in model.named_buffers()}
            model.update_normalization(obs)
            for name, buffer in model.named_buffers():
                old = before[name]
                if buffer is not old:
                    old.copy_(buffer)
                    owner, _, leaf = name.rpartition(".")
                    setattr(model.get_submodule(owner), leaf, old)

    def _update_actor_distribution(self, batch: Any) -> None:
        """The actor's action distribution at the batch's observations, as rsl-rl's ``actor(..., stochastic_output=
        True)`` sets it, without the sample it draws and drops there: ``torch.normal`` checks its standard deviations
        on the host, a synchronization per minibatch (seen on an H200). A recurrent actor keeps rsl-rl's call."""
        actor = self.actor
        if actor.is_recurrent or batch.masks is not None:
            actor(batch.observations, masks=batch.masks, hidden_state=batch.hidden_states[0], stochastic_output=True)
            return
        actor.distribution.update(actor.mlp(actor.get_latent(batch.observations, None, batch.hidden_states[0])))

    def save(self) -> dict:
        """rsl-rl's saved dict, the optimizer state as a stock Adam's (:func:`stock_optimizer_state`)."""
        saved = super().save()
        saved["optimizer_state_dict"] = stock_optimizer_state(saved["optimizer_state_dict"], self._learning_rate)
        return saved

    def load(self, loaded_dict: dict, load_cfg: dict | None, strict: bool) -> bool:
        """rsl-rl's load of a dict saved by either update; the optimizer keeps its own flags and tensor ``lr``."""
        state = loaded_dict.get("optimizer_state_dict")
        if state is not None:
            own = self.optimizer.param_groups
            groups = [
                {
                    **saved,
                    "lr": float(saved["lr"]),
                    **{k: mine[k] for k in ("fused", "foreach", "capturable")},
                }
                for saved, mine in zip(state["param_groups"], own, strict=True)
            ]
            loaded_dict = {**loaded_dict, "optimizer_state_dict": {**state, "param_groups": groups}}
        loads_iteration = super().load(loaded_dict, load_cfg, strict)
        self._adopt_written_learning_rate()
        return loads_iteration
