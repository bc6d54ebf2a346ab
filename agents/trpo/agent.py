"""TRPO agent: rollout workers + numpy actors + the jitted learner, with checkpoints.

Typical use::

    agent = TRPO(env_factory, TRPOConfig(), seed=0)
    for _ in range(100):
        metrics = agent.update()      # Collect 1024 steps, one policy + value update.
    agent.save('trpo.npz')
    evaluation_actor = agent.actor(deterministic=True)
"""

import math
import time
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence

import jax
import numpy as np

from agents import checkpointing
from agents import core
from agents import observations as observations_lib
from agents import ray_runtime
from agents import running_stats
from agents.trpo import actor as trpo_actor
from agents.trpo import config as trpo_config
from agents.trpo import learning
from agents.trpo import networks as trpo_networks
from agents.trpo import workers as workers_lib

AGENT_KIND = 'trpo'
_VARIABLE_NAMES = ('policy', 'value', 'normalizer')


def time_left(steps: np.ndarray, time_limit: int) -> np.ndarray:
    """(N, 1) what the value function sees of the time at each step: 1 - t / time_limit, 0 from the limit."""
    return (1.0 - np.minimum(steps, time_limit) / time_limit).astype(np.float32)[:, None]


def with_time_left(inputs: learning.LearnerInputs, steps: np.ndarray,
                   time_limit: int) -> learning.LearnerInputs:
    """Shows the value function the time left, 1 - t / time_limit, and ends its MDP at the limit.

    A value that sees the time can tell the limit's last state from any other, so the limit is a
    termination to it: no bootstrap from a successor with no time left.
    """
    discounts = np.where(steps + 1 >= time_limit, 0.0, inputs.discounts).astype(np.float32)
    return inputs._replace(value_extras=time_left(steps, time_limit),
                           next_value_extras=time_left(steps + 1, time_limit),
                           discounts=discounts)


def make_workers(env_factory: workers_lib.EnvFactory, seed: int, num_workers: int,
                 scale_actions: bool = False, backend: str = 'local',
                 ray_address: Optional[str] = None, envs_per_worker: int = 1) -> workers_lib.RolloutWorkers:
    """`num_workers` rollout workers of `backend`, each stepping `envs_per_worker` environments:
    'local' steps 0 or 1 worker in this process and more in as many processes; 'ray' runs them as
    Ray actors (at least one, one environment each)."""
    ray_runtime.check_backend(backend)
    if num_workers < 0:
        raise ValueError(f'`num_workers` must be >= 0, got {num_workers!r}')
    if backend == 'ray':
        if envs_per_worker != 1:
            raise ValueError(f'`envs_per_worker` {envs_per_worker} needs the local backend: Ray actors step '
                             'one environment each')
        from agents.trpo import ray_workers  # pylint: disable=import-outside-toplevel
        return ray_workers.RayWorkers(env_factory, seed, max(num_workers, 1), scale_actions, ray_address)
    if num_workers <= 1:
        return workers_lib.InProcessWorkers(env_factory, seed, scale_actions=scale_actions,
                                            envs_per_worker=envs_per_worker)
    return workers_lib.LocalProcessWorkers(env_factory, seed, num_workers, scale_actions=scale_actions,
                                           envs_per_worker=envs_per_worker)


class TRPO(core.VariableSource, core.Saveable):
    """Baselines-style parallel TRPO on a dm_env with bounded continuous actions.

    Args:
      env_factory: picklable `env_factory(seed) -> dm_env.Environment`; called once
        here for the specs and once in every worker.
      config: hyperparameters; defaults are the paper's.
      seed: seeds parameters, value minibatches, environments and action noise.
      num_workers: overrides `config.num_workers`; 0 or 1 steps the environment in
        this process (local backend), more starts that many processes or Ray actors.
      workers: a ready `RolloutWorkers` to use instead.
      backend: 'local' (processes on this machine) or 'ray' (actors on a Ray cluster); both
        give the same batches.
      ray_address: with the 'ray' backend, the cluster to join (`agents.ray_runtime.connect`).
    """

    def __init__(self, env_factory: workers_lib.EnvFactory,
                 config: Optional[trpo_config.TRPOConfig] = None, seed: int = 0,
                 num_workers: Optional[int] = None,
                 workers: Optional[workers_lib.RolloutWorkers] = None,
                 backend: str = 'local', ray_address: Optional[str] = None):
        self.config = config = config if config is not None else trpo_config.TRPOConfig()
        self._env_factory = env_factory
        self._seed = seed
        environment = env_factory(seed)
        try:
            self.environment_spec = core.make_environment_spec(environment)
        finally:
            environment.close()
        action_spec = self.environment_spec.actions
        if not core.is_bounded_continuous(action_spec):
            raise ValueError('TRPO needs a float BoundedArray action spec, the environment '
                             f'has {action_spec!r}')
        self.observation_size = observations_lib.observation_size(
            self.environment_spec.observations)
        self.action_size = int(np.prod(action_spec.shape))

        self.networks = trpo_networks.make_networks(
            self.observation_size, self.action_size, config.hidden_sizes, config.initial_log_std,
            value_extra_inputs=1 if config.value_time_limit else 0)
        self.learner = learning.TRPOLearner(self.networks, config, jax.random.PRNGKey(seed))
        self.normalizer = (running_stats.RunningMeanStd(self.observation_size)
                           if config.normalize_observations else None)

        if workers is None:
            num_workers = config.num_workers if num_workers is None else num_workers
            workers = make_workers(env_factory, seed, num_workers, config.scale_actions, backend,
                                   ray_address, config.envs_per_worker)
        self.workers = workers

        self.num_steps = 0
        self.num_episodes = 0
        self.timing = {'collect_seconds': 0.0, 'environment_seconds': 0.0,
                       'actor_seconds': 0.0, 'learner_seconds': 0.0}

    @property
    def num_updates(self) -> int:
        return int(self.learner.state.num_updates)

    def _normalizer_params(self) -> Optional[running_stats.NormalizerParams]:
        return None if self.normalizer is None else self.normalizer.params()

    def update(self) -> Dict[str, Any]:
        """Collects `timesteps_per_batch` steps and applies one TRPO update.

        Returns:
          Metrics: the learner's (mean_kl, surrogate_improvement, line_search_steps,
          step_accepted, entropy, value_loss, ...), the returns of episodes that
          finished in this batch, and where the time went.
        """
        start = time.perf_counter()
        acting_normalizer = self._normalizer_params()
        batch = self.workers.collect(self.get_variables(['policy'])[0], acting_normalizer,
                                     self.config.timesteps_per_batch)
        collected = time.perf_counter()

        normalize = trpo_actor.normalize_or_cast
        observations = normalize(batch.observations, acting_normalizer)
        next_observations = normalize(batch.next_observations, acting_normalizer)
        if self.normalizer is not None:  # Baselines updates ob_rms before the step.
            self.normalizer.update(batch.observations)
        inputs = learning.LearnerInputs(
            observations=observations, next_observations=next_observations,
            update_observations=normalize(batch.observations, self._normalizer_params()),
            actions=batch.actions, rewards=batch.rewards, discounts=batch.discounts,
            ends=batch.ends.astype(np.float32))
        if self.config.value_time_limit:
            inputs = with_time_left(inputs, batch.steps, self.config.value_time_limit)
        metrics: Dict[str, Any] = self.learner.update(inputs)
        learned = time.perf_counter()

        self.num_steps += len(batch.rewards)
        self.num_episodes += len(batch.episode_returns)
        step_timing = {
            'collect_seconds': collected - start, 'learner_seconds': learned - collected,
            'environment_seconds': batch.environment_seconds,
            'actor_seconds': batch.actor_seconds}
        for key, value in step_timing.items():
            self.timing[key] += value
        metrics.update(step_timing)
        metrics.update(
            episode_returns=batch.episode_returns.tolist(),
            episode_lengths=batch.episode_lengths.tolist(),
            mean_episode_return=(float(np.mean(batch.episode_returns))
                                 if len(batch.episode_returns) else math.nan),
            restarted_workers=batch.restarted_workers.tolist(),
            num_truncations=int(batch.truncations.sum()),
            num_terminations=int(batch.terminations.sum()),
            num_updates=self.num_updates, num_steps=self.num_steps,
            num_episodes=self.num_episodes)
        return metrics

    def train(self, num_steps: int,
              callback: Optional[Callable[[Dict[str, Any]], Optional[bool]]] = None
              ) -> List[Dict[str, Any]]:
        """Updates until `num_steps` more environment steps were collected.

        Args:
          num_steps: environment steps to collect (rounded up to whole batches).
          callback: called with each update's metrics; returning True stops early.

        Returns:
          The metrics of every update.
        """
        if num_steps < 0:
            raise ValueError(f'`num_steps` must be non-negative, got {num_steps!r}')
        history = []
        target = self.num_steps + num_steps
        while self.num_steps < target:
            metrics = self.update()
            history.append(metrics)
            if callback is not None and callback(metrics):
                break
        return history

    def actor(self, deterministic: bool = True, seed: int = 0) -> trpo_actor.TRPOActor:
        """An actor on the current policy; its `update()` pulls newer variables."""
        return trpo_actor.TRPOActor(
            self.get_variables(['policy'])[0], self._normalizer_params(),
            self.environment_spec.observations, self.environment_spec.actions,
            seed=seed, deterministic=deterministic, variable_source=self,
            scale_actions=self.config.scale_actions)

    def get_variables(self, names: Optional[Sequence[str]] = None) -> List[Any]:
        """Numpy copies of 'policy', 'value' params and 'normalizer' (or None)."""
        names = _VARIABLE_NAMES if names is None else names
        state = self.learner.state
        out = []
        for name in names:
            if name == 'policy':
                out.append(jax.device_get(state.policy_params))
            elif name == 'value':
                out.append(jax.device_get(state.value_params))
            elif name == 'normalizer':
                out.append(self._normalizer_params())
            else:
                raise ValueError(f'unknown variable {name!r}; known: {_VARIABLE_NAMES!r}')
        return out

    # Checkpoints. The workers' running episodes are saved too; `restore(path, workers=True)` replays
    # them, so that a resumed training run collects the batches the killed one would have.

    def save(self, path: str, run_state: Optional[Mapping[str, Any]] = None) -> None:
        """Writes params, value optimizer state, normalizer, RNG key, counters and the workers' rollouts
        (their running episodes and action noise, so that a resumed run continues exactly), and
        `run_state`, the training run's own JSON-able state, in the same atomic file."""
        arrays = checkpointing.flatten_tree('state', self.learner.state)
        if self.normalizer is not None:
            arrays.update(checkpointing.flatten_tree('normalizer', self.normalizer.state()))
        worker_states = self.workers.state()
        for index, state in enumerate(worker_states):
            arrays.update({f'workers/{index}/{name}': value for name, value in state.items()})
        checkpointing.save(
            path, agent=AGENT_KIND, config=checkpointing.config_to_dict(self.config),
            arrays=arrays,
            extra={'num_steps': self.num_steps, 'num_episodes': self.num_episodes,
                   'observation_size': self.observation_size,
                   'action_size': self.action_size, 'num_workers_saved': len(worker_states),
                   'timing': dict(self.timing), 'run_state': dict(run_state or {})})

    def restore(self, path: str, workers: bool = False) -> None:
        """Loads a checkpoint saved by an agent of the same shapes; with `workers`, the workers also
        continue the rollouts it saved (a resumed training run), which needs as many workers."""
        checkpoint = checkpointing.load(path, agent=AGENT_KIND,
                                        config_cls=trpo_config.TRPOConfig)
        extra = checkpoint.extra
        checkpointing.check_extras_match(
            path, extra, {'observation_size': self.observation_size, 'action_size': self.action_size})
        stored = checkpointing.config_from_dict(trpo_config.TRPOConfig, checkpoint.config)
        if stored.hidden_sizes != self.config.hidden_sizes:
            raise checkpointing.CheckpointError(
                path, f'hidden_sizes {stored.hidden_sizes!r} != {self.config.hidden_sizes!r}')
        if stored.value_time_limit != self.config.value_time_limit:
            raise checkpointing.CheckpointError(
                path, f'value_time_limit {stored.value_time_limit!r} != {self.config.value_time_limit!r}')
        state = checkpointing.unflatten_like(path, 'state', self.learner.state,
                                             checkpoint.arrays)
        self.learner.state = jax.tree.map(jax.numpy.asarray, state)
        if self.normalizer is not None:
            self.normalizer.set_state(checkpointing.unflatten_like(
                path, 'normalizer', self.normalizer.state(), checkpoint.arrays))
        self.num_steps = int(extra['num_steps'])
        self.num_episodes = int(extra['num_episodes'])
        self.timing.update(extra.get('timing', {}))
        saved = extra.get('num_workers_saved')
        if workers and saved is not None and stored.envs_per_worker != self.config.envs_per_worker:
            raise checkpointing.CheckpointError(
                path, f'the run stepped {stored.envs_per_worker} environments per worker, this agent '
                f'{self.config.envs_per_worker}: resume with the same, or its batches differ')
        if workers and saved is not None:
            states = [{name[len(f'workers/{i}/'):]: value for name, value in checkpoint.arrays.items()
                       if name.startswith(f'workers/{i}/')} for i in range(saved)]
            try:
                self.workers.restore(states)
            except ValueError as e:
                raise checkpointing.CheckpointError(path, str(e)) from e

    def load_weights(self, path: str) -> None:
        """Starts from a checkpoint's policy, value function and normalizer, as fine-tuning does.

        Unlike `restore`, the counters, the value optimizer and the RNG key stay this agent's, so that
        steps and updates count the new training only.
        """
        fresh, fresh_timing = self.learner.state, dict(self.timing)
        self.restore(path)
        self.timing = fresh_timing
        self.learner.state = self.learner.state._replace(
            value_opt_state=fresh.value_opt_state, key=fresh.key, num_updates=fresh.num_updates)
        self.num_steps = self.num_episodes = 0

    @staticmethod
    def checkpoint_config(path: str) -> trpo_config.TRPOConfig:
        """The TRPOConfig a checkpoint was trained with."""
        checkpoint = checkpointing.load(path, agent=AGENT_KIND,
                                        config_cls=trpo_config.TRPOConfig)
        return checkpointing.config_from_dict(trpo_config.TRPOConfig, checkpoint.config)

    @classmethod
    def from_checkpoint(cls, path: str, env_factory: workers_lib.EnvFactory,
                        seed: int = 0, num_workers: Optional[int] = None, workers: bool = False,
                        backend: str = 'local', ray_address: Optional[str] = None) -> 'TRPO':
        """Builds an agent with the checkpoint's config and restores its state (`workers`: and its
        workers' rollouts, to resume training, on either backend)."""
        config = cls.checkpoint_config(path)
        agent = cls(env_factory, config, seed=seed, num_workers=num_workers, backend=backend,
                    ray_address=ray_address)
        try:
            agent.restore(path, workers=workers)
        except BaseException:
            agent.close()
            raise
        return agent

    def close(self) -> None:
        self.workers.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def actor_from_checkpoint(path: str, environment_spec: core.EnvironmentSpec, deterministic: bool = True,
                          seed: int = 0) -> trpo_actor.TRPOActor:
    """The actor of a TRPO checkpoint, from its policy parameters and normalizer alone.

    Acting needs neither the learner nor workers: building a `TRPO` to restore one initialises and compiles
    the learner (about 2.5 s a policy on CPU), which every process that only acts would pay.

    Raises:
      agents.checkpointing.CheckpointError: the file is missing, corrupt, not a TRPO checkpoint, or for
        observations or actions of other sizes than `environment_spec`'s.
    """
    checkpoint = checkpointing.load(path, agent=AGENT_KIND, config_cls=trpo_config.TRPOConfig)
    config = checkpointing.config_from_dict(trpo_config.TRPOConfig, checkpoint.config)
    observation_size = observations_lib.observation_size(environment_spec.observations)
    action_size = int(np.prod(environment_spec.actions.shape))
    checkpointing.check_extras_match(
        path, checkpoint.extra, {'observation_size': observation_size, 'action_size': action_size})
    networks = trpo_networks.make_networks(observation_size, action_size, config.hidden_sizes)
    shapes = jax.eval_shape(networks.policy.init, jax.random.PRNGKey(0),
                            jax.ShapeDtypeStruct((1, observation_size), np.float32))
    template = jax.tree.map(lambda shape: np.zeros(shape.shape, shape.dtype), shapes)
    policy_params = checkpointing.unflatten_like(path, 'state.policy_params', template, checkpoint.arrays)
    normalizer = None
    if config.normalize_observations:
        statistics = running_stats.RunningMeanStd(observation_size)
        statistics.set_state(
            checkpointing.unflatten_like(path, 'normalizer', statistics.state(), checkpoint.arrays))
        normalizer = statistics.params()
    return trpo_actor.TRPOActor(policy_params, normalizer, environment_spec.observations,
                                environment_spec.actions, seed=seed, deterministic=deterministic,
                                scale_actions=config.scale_actions)
