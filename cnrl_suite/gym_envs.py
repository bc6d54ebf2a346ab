"""The suite's tasks, and a selector's decisions, as Gymnasium environments for other libraries' agents.

    import gymnasium as gym
    import cnrl_suite.gym_envs  # Registers the ids below.

    env = gym.make('cnrl_suite/Lift-v0', alpha_h=1.0)    # keyword arguments: the task config's overrides
    env = gym.make('cnrl_suite/Lift-v0', flatten=True)   # one float32 Box, for MLP agents
    observation, info = env.reset(seed=0)                # the start `cnrl_suite.load('lift', seed=0)` draws
    env = gym.make('cnrl_suite/Selector-v0', selector='root', invalid_child='mask')
    env.unwrapped.action_masks()                         # what sb3-contrib's MaskablePPO reads

Ids: `cnrl_suite/Orient-v0`, `Lift-v0`, `Stack-v0`, `GraspAndStack-v0` and `Selector-v0`.

A task is shimmy's `DmControlCompatibilityV0` over `tasks.load`: it already gives the `Dict` observation
space and the `Box` action space from the dm_env specs, `terminated` at discount 0 and `truncated` at the
time limit, `reset(seed=...)` reseeding composer's random state (so the starts are the task's for that
seed) and `rgb_array` rendering. Added here (`TaskEnv`): `info['outcome']`, the task's outcome; seeded
resets that match a fresh load's starts for every task; a `close` that may be called twice; the
`flatten` option (one float32 `Box` by `gymnasium.spaces.flatten`); and a camera of
the world to render from. The selector's SMDP is not a composer environment, so `SelectorEnv` adapts
`hierarchy.SelectorEnvironment` itself.
"""

from typing import Optional

import gymnasium
from gymnasium import spaces
import numpy as np
from shimmy import dm_control_compatibility

from cnrl_suite import hierarchy
from cnrl_suite import learned
from cnrl_suite import library
from cnrl_suite import rendering
import tasks

TASK_IDS = {'orient': 'cnrl_suite/Orient-v0', 'lift': 'cnrl_suite/Lift-v0', 'stack': 'cnrl_suite/Stack-v0',
            'grasp_and_stack': 'cnrl_suite/GraspAndStack-v0'}
SELECTOR_ID = 'cnrl_suite/Selector-v0'


class TaskEnv(gymnasium.Wrapper):
    """shimmy's wrapper of one task, with the task's outcome in `info['outcome']` (None while the episode
    runs, then 'success', a failure's name or 'time_limit'), seeded resets that give the starts a fresh
    `tasks.load(task, seed=seed)` gives, and a `close` that may be called twice.

    Reseeding composer's random state is not enough once a task has run an episode: Stack forms its
    library of grasps on its first reset, drawing from the random state, so a later reseed would draw
    other starts. A seeded reset after the first therefore loads the task again with that seed.
    """

    def __init__(self, env: dm_control_compatibility.DmControlCompatibilityV0, task: str, overrides: dict,
                 flatten: bool = False):
        super().__init__(env)
        self.metadata = dict(env.metadata, render_modes=['rgb_array'])  # No window: rendered offscreen.
        self._task, self._overrides = task, dict(overrides)
        self._started = self._closed = False
        self._dict_space = env.observation_space
        if flatten:  # Unbounded entries: a float32 Box of them loses no bound.
            size = spaces.flatdim(self._dict_space)
            self.observation_space = spaces.Box(-np.inf, np.inf, (size,), np.float32)
        self._flatten = flatten

    def _observation(self, observation):
        if not self._flatten:
            return observation
        return spaces.flatten(self._dict_space, observation).astype(np.float32)

    def reset(self, *, seed=None, options=None):
        if seed is not None and self._started:
            shimmed = self.env.unwrapped
            previous, shimmed._env = shimmed._env, tasks.load(self._task, seed=seed, **self._overrides)
            previous.close()
        self._started = True
        observation, info = self.env.reset(seed=seed, options=options)
        return self._observation(observation), dict(info, outcome=None)

    def step(self, action):
        observation, reward, terminated, truncated, info = self.env.step(action)
        outcome = self.env.unwrapped.task.outcome
        return self._observation(observation), float(reward), terminated, truncated, dict(
            info, outcome=None if outcome is None else outcome.value)

    def close(self):
        if not self._closed:  # shimmy's close frees the physics twice; the task's own close once.
            self._closed = True
            self.env.unwrapped._env.close()  # pylint: disable=protected-access


def make_task(task: str, flatten: bool = False, render_mode: Optional[str] = None, camera: str = 'front',
              width: int = 320, height: int = 240, **overrides) -> gymnasium.Env:
    """A task as a Gymnasium environment.

    Args:
      task: one of `tasks.TASKS`.
      flatten: one float32 `Box` observation (the `Dict`'s entries in its key order) instead of the `Dict`.
      render_mode: None or 'rgb_array'.
      camera: the world camera `render` uses (`rendering.CAMERAS`).
      width, height: the rendered image's size.
      **overrides: fields of the task's config.
    """
    if camera not in rendering.CAMERAS:
        raise ValueError(f'`camera` must be one of {rendering.CAMERAS}, got {camera!r}')
    if render_mode not in (None, 'rgb_array'):
        raise ValueError(f"`render_mode` must be None or 'rgb_array', got {render_mode!r}")
    environment = TaskEnv(dm_control_compatibility.DmControlCompatibilityV0(
        tasks.load(task, **overrides), render_mode=render_mode,
        render_kwargs=dict(camera_id=camera, width=width, height=height)), task, overrides, flatten)
    return environment


class SelectorEnv(gymnasium.Env):
    """One selector's decisions in the full task, as `hierarchy.SelectorEnvironment` gives them: a
    `Discrete` choice of child, the selector's state as a float32 `Box`, the selector's reward gathered
    while the child ran, and the other selectors acting with their own policies.

    `action_masks()` says which children may be chosen (all of them in the paper's no-op variant, where a
    child outside its region answers with a no-op step; only those inside their regions with
    `invalid_child='mask'`, where choosing another raises). `info['env_steps']` is how many environment
    steps the decision took, `info['discount']` the SMDP's discount and `info['outcome']` the episode's
    outcome once it ended.

    Args:
      network: 'flat' or 'multilevel'.
      concepts: 'learned' (the shipped weights) or 'scripted'.
      selector: the selector that acts (`library.ROOT`, or in the multilevel network `library.GRASP`).
      invalid_child: 'noop' (the paper's, and our training's) or 'mask' for this selector; the others mask.
      grasp_checkpoint: a `train_selector` DQN checkpoint for Grasp while the root acts (default its rule).
      regions: 'deployment' or 'training' validity regions.
      invalid_choice_penalty: what a no-op choice costs, as a share of the selector's best step reward.
    """

    metadata = {'render_modes': []}

    def __init__(self, network: str = 'multilevel', concepts: str = 'learned', selector: str = library.ROOT,
                 invalid_child: str = 'noop', grasp_checkpoint: Optional[str] = None,
                 regions: str = 'deployment', invalid_choice_penalty: float = 0.1):
        frozen = learned.dqn_selector_policies({library.GRASP: grasp_checkpoint}, network, concepts, 'mask')
        built = library.build(network, concepts, invalid_child={selector: invalid_child}, regions=regions,
                              **frozen)
        self._loop = hierarchy.HierarchicalLoop(built, tasks.load('grasp_and_stack'), keep_trace=False,
                                                invalid_choice_penalty=invalid_choice_penalty)
        self._decisions = hierarchy.SelectorEnvironment(self._loop, selector)
        spec = self._decisions.observation_spec()
        self.observation_space = spaces.Box(-np.inf, np.inf, spec['state'].shape, np.float32)
        self.action_space = spaces.Discrete(self._decisions.action_spec().num_values)
        self.children = list(built[self._decisions.selector].children)
        self._mask = np.ones(self.action_space.n, bool)

    def _observe(self, timestep):
        self._mask = np.asarray(timestep.observation['legal_actions']) > 0
        return np.asarray(timestep.observation['state'], np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        if seed is not None:  # The full task's starts for this seed, from its next episode on.
            self._loop.environment.random_state.seed(seed)
            if self._decisions.selector != self._loop.network.root:
                self._loop.reset()
        timestep = self._decisions.reset()
        return self._observe(timestep), dict(action_mask=self._mask.copy(), outcome=None)

    def step(self, action):
        steps = self._loop.env_steps
        timestep = self._decisions.step(int(action))
        observation = self._observe(timestep)
        terminated = timestep.last() and timestep.discount == 0
        truncated = timestep.last() and not terminated
        outcome = self._loop.outcome if self._loop.episode_over else None
        info = dict(env_steps=self._loop.env_steps - steps, discount=float(timestep.discount),
                    action_mask=self._mask.copy(), outcome=None if outcome is None else outcome.value)
        return observation, float(timestep.reward), bool(terminated), bool(truncated), info

    def action_masks(self) -> np.ndarray:
        """Which children the next decision may choose (bool, one per child)."""
        return self._mask.copy()

    def close(self):
        self._loop.environment.close()


def _register() -> None:
    for task, env_id in TASK_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(env_id, entry_point='cnrl_suite.gym_envs:make_task', kwargs=dict(task=task))
    if SELECTOR_ID not in gymnasium.registry:
        gymnasium.register(SELECTOR_ID, entry_point='cnrl_suite.gym_envs:SelectorEnv')


_register()
