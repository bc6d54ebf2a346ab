"""A composer environment that steps the physics once per control step.

Where composer.Environment's time goes, measured on grasp_and_stack (2.4 s profiled for 3,000 steps):
the observation updater's buffer bookkeeping, about 0.8 s, of which most is scheduling the next control
step for each of 19 observables; a Python loop of hooks per physics substep; and, by default, an MJCF
recompile at every reset. Our tasks have no per-substep hooks, and their observables are plain reads
of the latest state (no delay, buffer, update interval or aggregator). So this environment keeps
composer's hooks and their order, does `physics.step(nstep=n_sub_steps)` in one call, reads each
observable once per control step, and compiles the model once. It falls back to composer's own pieces
for a task that has per-substep hooks or observables that need buffering.
"""

import collections
import logging

from dm_control import composer
from dm_control.composer import observation
from dm_control.composer.environment import _callable_is_trivial  # pylint: disable=protected-access
from dm_control.rl import control
import dm_env
import mujoco
from dm_env import specs
import numpy as np


class FastEnvironment(composer.Environment):
    """`composer.Environment` with one `physics.step(nstep)` and one observation update per step."""

    def __init__(self, task, random_state=None, **kwargs):
        kwargs.setdefault('strip_singleton_obs_buffer_dim', True)
        kwargs.setdefault('max_reset_attempts', 5)  # A start state whose IK fails is redrawn.
        super().__init__(task, random_state=random_state, recompile_mjcf_every_episode=False, **kwargs)
        self._step_in_one_call = not self._has_substep_hooks()
        self.start_redraws = 0  # Starts drawn again because their IK failed, over this environment's life.

    def reset(self):
        """composer's reset, drawing the start again when its IK fails (up to `max_reset_attempts`).

        An unreachable draw is part of the start distribution, not an error: the redraws are counted in
        `start_redraws` and logged at debug level, not as the errors composer logs. The draws are the same as composer's.
        """
        self._check_open()
        failed_attempts = 0
        while True:
            try:
                return self._reset_attempt()
            except composer.EpisodeInitializationError as error:
                failed_attempts += 1
                self.start_redraws += 1
                logging.debug('start state drawn again (%d of %d): %s', failed_attempts,
                              self._max_reset_attempts, error)
                if failed_attempts >= self._max_reset_attempts:
                    raise

    def _reset_attempt(self):
        """composer's reset attempt without the forward pass at MuJoCo's reset state.

        `physics.reset_context()` runs `mj_forward` twice: once at `qpos0`, where every body sits at the
        origin and the props overlap the arm (as costly as ten physics steps), and once after the task
        has set the start. Nothing a task's `initialize_episode` does reads what the first computes
        (it sets positions and velocities, and IK and settling run their own forward passes), so only
        the second is kept: the same start, bit for bit.
        """
        if self._mjcf_never_compiled:  # Compiled once (`recompile_mjcf_every_episode=False`).
            return super()._reset_attempt()
        if self._fixed_initial_state:
            self._random_state.set_state(self._fixed_random_state)
        physics = self._physics
        mujoco.mj_resetData(physics.model.ptr, physics.data.ptr)
        self._hooks.initialize_episode(self._physics_proxy, self._random_state)
        physics.after_reset()
        self._observation_updater.reset(self._physics_proxy, self._random_state)
        self._reset_next_step = False
        return dm_env.TimeStep(step_type=dm_env.StepType.FIRST, reward=None, discount=None,
                               observation=self._observation_updater.get_observation())

    def episode_start_state(self) -> dict:
        """What the next `reset` draws from, as named arrays: the random state, and the task's state
        across episodes (`episode_start_state` of a task that has one).

        Saved before a reset and restored in a fresh environment of the same task, the reset and
        the same actions after it give the same episode, bit for bit: a killed training run replays
        its workers' running episodes from these to resume exactly.
        """
        kind, keys, position, has_gauss, cached_gaussian = self.random_state.get_state(legacy=True)
        arrays = {'random/keys': keys.copy(), 'random/position': np.array(position),
                  'random/has_gauss': np.array(has_gauss), 'random/cached_gaussian': np.array(cached_gaussian)}
        assert kind == 'MT19937', kind
        task_state = getattr(self._task, 'episode_start_state', None)
        if task_state is not None:
            arrays.update({f'task/{k}': v for k, v in task_state().items()})
        return arrays

    def set_episode_start_state(self, arrays) -> None:
        """Restores what `episode_start_state` returned; the next `reset` starts that episode."""
        self.random_state.set_state(('MT19937', np.asarray(arrays['random/keys'], np.uint32),
                                     int(arrays['random/position']), int(arrays['random/has_gauss']),
                                     float(arrays['random/cached_gaussian'])))
        task = {k[len('task/'):]: v for k, v in arrays.items() if k.startswith('task/')}
        if task:
            self._task.set_episode_start_state(task)
        self._reset_next_step = True

    def close(self):
        """Frees the physics; closing again does nothing, and `reset` or `step` after it raises."""
        if self._physics is not None:
            super().close()

    def _check_open(self):
        if self._physics is None:
            raise RuntimeError('this environment is closed; load the task again to run more episodes')

    def add_extra_hook(self, hook_name, hook_callable):
        super().add_extra_hook(hook_name, hook_callable)
        self._step_in_one_call = not self._has_substep_hooks()

    def _make_observation_updater(self):
        observables = self._task.observables
        if all(_is_plain(obs) for obs in observables.values() if obs.enabled):
            return LatestValueUpdater(observables)
        return observation.Updater(observables, self._task.physics_steps_per_control_step,
                                   self._strip_singleton_obs_buffer_dim)

    def _has_substep_hooks(self) -> bool:
        hooks = self._hooks
        return bool(not _callable_is_trivial(self._task.before_substep)
                    or not _callable_is_trivial(self._task.after_substep)
                    or hooks._before_substep.entity_hooks or hooks._before_substep.extra_hooks  # pylint: disable=protected-access
                    or hooks._after_substep.entity_hooks or hooks._after_substep.extra_hooks)  # pylint: disable=protected-access

    def _step_physics(self):
        """`physics.step(n_sub_steps)` without its context manager: the same MuJoCo calls and check.

        Like dm_control's legacy step it finishes the step mj_step1 began, takes the rest with mj_step,
        and ends with mj_step1 so that positions, contacts and sensors match the new state.
        """
        physics = self._physics
        model, data = physics.model.ptr, physics.data.ptr
        if not physics.legacy_step or model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4:
            physics.step(self._n_sub_steps)
            return
        warnings_before = data.warning.number.copy()
        mujoco.mj_step2(model, data)
        if self._n_sub_steps > 1:
            mujoco.mj_step(model, data, self._n_sub_steps - 1)
        mujoco.mj_step1(model, data)
        new_warnings = data.warning.number > warnings_before
        if new_warnings.any():
            names = np.compress(new_warnings, list(mujoco.mjtWarning.__members__))
            raise control.PhysicsError(f'Physics state is invalid. Warning(s) raised: {", ".join(names)}')

    def step(self, action):
        """Updates the environment using the action and returns a `TimeStep`."""
        self._check_open()
        if self._reset_next_step:
            self._reset_next_step = False
            return self.reset()

        self._hooks.before_step(self._physics_proxy, action, self._random_state)
        self._observation_updater.prepare_for_next_control_step()
        physics_is_divergent = False
        try:
            if self._step_in_one_call:
                self._step_physics()
            else:
                for i in range(self._n_sub_steps):
                    self._substep(action)
                    if i < self._n_sub_steps - 1:
                        self._observation_updater.update()
        except control.PhysicsError:
            if self._raise_exception_on_physics_error:
                raise
            physics_is_divergent = True
        self._hooks.after_step(self._physics_proxy, self._random_state)
        self._observation_updater.update()

        if physics_is_divergent:
            reward, discount, terminating = 0.0, 0.0, True
        else:
            reward = self._task.get_reward(self._physics_proxy)
            discount = self._task.get_discount(self._physics_proxy)
            terminating = (self._task.should_terminate_episode(self._physics_proxy)
                           or self._physics.time() >= self._time_limit)
        obs = self._observation_updater.get_observation()
        if not terminating:
            return dm_env.TimeStep(dm_env.StepType.MID, reward, discount, obs)
        self._reset_next_step = True
        return dm_env.TimeStep(dm_env.StepType.LAST, reward, discount, obs)


def _is_plain(obs) -> bool:
    """Whether an observable is a plain read of the latest state, with nothing to buffer."""
    return (obs.update_interval == 1 and not obs.delay and obs.buffer_size in (None, 1)
            and obs.aggregator is None)


class LatestValueUpdater:
    """The part of composer's observation `Updater` that plain observables need: read each once a step.

    Same interface and same values as `observation.Updater` with singleton buffers stripped, without
    the per-observable buffers and update schedules that composer keeps for delayed observables.
    """

    def __init__(self, observables):
        self._observables = observables
        self._callables = None
        self._latest = None

    def reset(self, physics, random_state):
        self._callables = collections.OrderedDict(
            (name, obs.observation_callable(physics, random_state))
            for name, obs in self._observables.items() if obs.enabled)
        self.update()

    def prepare_for_next_control_step(self):
        if self._callables is None:
            raise RuntimeError('`reset` must be called before `prepare_for_next_control_step`.')

    def update(self):
        # Our observables build fresh arrays every step, so they are handed out without a copy.
        self._latest = collections.OrderedDict(
            (name, np.asarray(read())) for name, read in self._callables.items())

    def get_observation(self):
        if self._latest is None:
            raise RuntimeError('`reset` must be called before `get_observation`.')
        return self._latest

    def observation_spec(self):
        return collections.OrderedDict(
            (name, specs.Array(shape=value.shape, dtype=value.dtype, name=name))
            for name, value in self.get_observation().items())
