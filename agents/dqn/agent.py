"""DQN agent (Baselines deepq) that is itself an `agents.core.Actor`.

It plugs straight into `agents.EnvironmentLoop`::

    agent = DQN(environment, DQNConfig(), seed=0)
    EnvironmentLoop(environment, agent).run(num_steps=20_000)
    greedy = agent.evaluation_actor()

`observe` writes transitions to replay; `update` runs Baselines' schedule: after
`learning_starts` steps, `gradient_steps` gradient steps (Baselines: 1) every `train_freq` steps and a
target copy every `target_update_period` steps. Illegal actions (observation key `legal_actions`)
are never taken, and target argmaxes range over the next state's legal actions.

Discounts (SMDP): with `use_env_discount` (default) the target is
``r + discount_t * Q_target(s', argmax_{a legal} Q(s', a))`` where `discount_t` is the
TimeStep's discount as given (gamma**k for a k-step option, 0 at termination); the
config's `discount` then plays no part. Otherwise `discount_t = discount * env discount`.
"""

import time
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Union

import dm_env
from dm_env import specs
import jax
import jax.numpy as jnp
import numpy as np

from agents import checkpointing
from agents import core
from agents import environment_loop
from agents.dqn import actor as dqn_actor
from agents.dqn import config as dqn_config
from agents.dqn import learning
from agents.dqn import networks as dqn_networks
from agents.dqn import replay as replay_lib

AGENT_KIND = 'dqn'


class DQN(core.Actor, core.VariableSource, core.Saveable):
    """Double DQN with legal-action masks and SMDP discounts.

    Args:
      environment_spec: an `agents.EnvironmentSpec` or the environment itself.
      config: hyperparameters; defaults are the paper's.
      seed: seeds network init, exploration and replay sampling.
    """

    def __init__(self, environment_spec: Union[core.EnvironmentSpec, dm_env.Environment],
                 config: Optional[dqn_config.DQNConfig] = None, seed: int = 0):
        if isinstance(environment_spec, dm_env.Environment):
            environment_spec = core.make_environment_spec(environment_spec)
        self.environment_spec = environment_spec
        self.config = config = config if config is not None else dqn_config.DQNConfig()
        action_spec = environment_spec.actions
        if not isinstance(action_spec, specs.DiscreteArray):
            raise ValueError(f'DQN needs a DiscreteArray action spec, got {action_spec!r}')
        self.num_actions = action_spec.num_values

        actor_seed, replay_seed = np.random.SeedSequence(seed).generate_state(2)
        adapter = dqn_actor.ObservationAdapter(environment_spec.observations, self.num_actions)
        self.feature_size = adapter.feature_size
        self.networks = dqn_networks.make_networks(self.feature_size, self.num_actions,
                                                   config.hidden_sizes)
        self.learner = learning.DQNLearner(self.networks, config, jax.random.PRNGKey(seed))
        self.replay = replay_lib.ReplayBuffer(config.replay_capacity, self.feature_size,
                                              self.num_actions)
        self._replay_rng = np.random.default_rng(int(replay_seed))
        self._actor = dqn_actor.DQNActor(
            self._numpy_params(), environment_spec.observations, action_spec,
            epsilon=self.epsilon, seed=int(actor_seed))
        self._adapter = self._actor.adapter

        self.num_steps = 0  # Environment steps observed.
        self._last_update_step = 0  # Step at which `update` last ran its schedule.
        self._features_tm1: Optional[np.ndarray] = None
        self.last_metrics: Dict[str, Any] = {}
        self.timing = {'act_seconds': 0.0, 'observe_seconds': 0.0, 'learn_seconds': 0.0}

    def epsilon(self) -> float:
        """Current exploration probability (Baselines' linear schedule)."""
        return self.config.epsilon(self.num_steps)

    def _numpy_params(self):
        return jax.device_get(self.learner.state.params)

    # core.Actor.

    def select_action(self, observation: Any):
        start = time.perf_counter()
        action = self._actor.select_action(observation)
        self.timing['act_seconds'] += time.perf_counter() - start
        return action

    def observe_first(self, timestep: dm_env.TimeStep) -> None:
        self._features_tm1 = self._adapter.features(timestep.observation)

    def observe(self, action: Any, next_timestep: dm_env.TimeStep) -> None:
        start = time.perf_counter()
        if self._features_tm1 is None:
            raise ValueError('`observe` called before `observe_first`')
        action = int(action)
        if not 0 <= action < self.num_actions:
            raise ValueError(f'`action` must be in [0, {self.num_actions}), got {action!r}')
        discount = float(next_timestep.discount)
        if not self.config.use_env_discount:
            discount *= self.config.discount
        features_t = self._adapter.features(next_timestep.observation)
        legal_t = self._adapter.legal(next_timestep.observation)
        if discount > 0 and not legal_t.any():
            raise ValueError('the next state has no legal action but a non-zero discount '
                             f'({discount!r}); its value would be undefined')
        self.replay.add(self._features_tm1, action, float(next_timestep.reward), discount,
                        features_t, legal_t)
        self._features_tm1 = None if next_timestep.last() else features_t
        self.num_steps += 1
        self.timing['observe_seconds'] += time.perf_counter() - start

    def update(self, wait: bool = False) -> None:
        """Runs the learning schedule for the latest environment step (idempotent)."""
        del wait  # Unused: learning is synchronous.
        step = self.num_steps
        if step == self._last_update_step:
            return
        self._last_update_step = step
        config = self.config
        if step <= config.learning_starts:
            return
        start = time.perf_counter()
        if step % config.train_freq == 0:
            for _ in range(config.gradient_steps):
                transitions = self.replay.sample(config.batch_size, self._replay_rng)
                self.last_metrics = self.learner.step(transitions)
            self._actor.set_params(self._numpy_params())
        if step % config.target_update_period == 0:
            self.learner.update_target()
        self.timing['learn_seconds'] += time.perf_counter() - start

    # Evaluation and training helpers.

    def evaluation_actor(self, seed: int = 0) -> dqn_actor.DQNActor:
        """An actor with `evaluation_epsilon` (0: greedy); `update()` refreshes it."""
        return dqn_actor.DQNActor(self._numpy_params(), self.environment_spec.observations,
                                  self.environment_spec.actions,
                                  epsilon=self.config.evaluation_epsilon, seed=seed,
                                  variable_source=self)

    def train(self, environment: dm_env.Environment, num_steps: int,
              callback: Optional[Callable[[Dict[str, Any]], None]] = None
              ) -> List[Dict[str, Any]]:
        """Runs whole episodes in `environment` until at least `num_steps` more steps.

        Returns:
          Each episode's figures from `EnvironmentLoop.run_episode`.
        """
        results = []

        def record(result):
            results.append(result)
            if callback is not None:
                callback(result)

        environment_loop.EnvironmentLoop(environment, self).run(num_steps=num_steps,
                                                                callback=record)
        return results

    def get_variables(self, names: Optional[Sequence[str]] = None) -> List[Any]:
        """Numpy copies of 'q' (online) and 'target' params."""
        names = ('q', 'target') if names is None else names
        out = []
        for name in names:
            if name == 'q':
                out.append(self._numpy_params())
            elif name == 'target':
                out.append(jax.device_get(self.learner.state.target_params))
            else:
                raise ValueError(f"unknown variable {name!r}; known: ('q', 'target')")
        return out

    # core.Saveable.

    def save(self, path: str, run_state: Optional[Mapping[str, Any]] = None) -> None:
        """Writes weights, optimizer state, counters, RNG states, (optionally) replay, and `run_state`,
        the training run's own JSON-able state, in the same atomic file."""
        arrays = checkpointing.flatten_tree('state', self.learner.state)
        if self.config.checkpoint_replay:
            arrays.update(checkpointing.flatten_tree('replay', self.replay.state()))
        if self._features_tm1 is not None:
            arrays['features_tm1'] = self._features_tm1
        checkpointing.save(
            path, agent=AGENT_KIND, config=checkpointing.config_to_dict(self.config),
            arrays=arrays,
            extra={'num_steps': self.num_steps, 'last_update_step': self._last_update_step,
                   'actor_rng': self._actor.rng.bit_generator.state,
                   'replay_rng': self._replay_rng.bit_generator.state,
                   'has_replay': self.config.checkpoint_replay,
                   'feature_size': self.feature_size, 'num_actions': self.num_actions,
                   'run_state': dict(run_state or {})})

    def restore(self, path: str) -> None:
        """Loads a checkpoint saved by a DQN with the same network shapes."""
        checkpoint = checkpointing.load(path, agent=AGENT_KIND,
                                        config_cls=dqn_config.DQNConfig)
        extra = checkpoint.extra
        checkpointing.check_extras_match(
            path, extra, {'feature_size': self.feature_size, 'num_actions': self.num_actions})
        state = checkpointing.unflatten_like(path, 'state', self.learner.state,
                                             checkpoint.arrays)
        if extra.get('has_replay'):
            names = [n for n in checkpoint.arrays if n.startswith('replay')]
            replay_state = {n[len("replay['"):-2]: checkpoint.arrays[n] for n in names}
            try:
                self.replay.set_state(replay_state)
            except (KeyError, ValueError) as e:
                raise checkpointing.CheckpointError(path, f'bad replay buffer ({e!r})') from e
        try:
            self._actor.rng.bit_generator.state = extra['actor_rng']
            self._replay_rng.bit_generator.state = extra['replay_rng']
            self.num_steps = int(extra['num_steps'])
            self._last_update_step = int(extra['last_update_step'])
        except (KeyError, TypeError, ValueError) as e:
            raise checkpointing.CheckpointError(path, f'bad counters or RNG state ({e!r})') from e
        self.learner.state = jax.tree.map(jnp.asarray, state)
        features = checkpoint.arrays.get('features_tm1')
        self._features_tm1 = None if features is None else np.array(features)
        self._actor.set_params(self._numpy_params())

    @classmethod
    def from_checkpoint(cls, path: str,
                        environment_spec: Union[core.EnvironmentSpec, dm_env.Environment],
                        seed: int = 0) -> 'DQN':
        """Builds a DQN with the checkpoint's config and restores its state."""
        checkpoint = checkpointing.load(path, agent=AGENT_KIND,
                                        config_cls=dqn_config.DQNConfig)
        config = checkpointing.config_from_dict(dqn_config.DQNConfig, checkpoint.config)
        agent = cls(environment_spec, config, seed=seed)
        agent.restore(path)
        return agent
