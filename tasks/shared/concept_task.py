"""A composer task that trains one concept: its definition supplies everything but the start state."""

from typing import Callable, Optional

from dm_control import composer
from dm_control.composer.observation import observable
import numpy as np

from tasks.shared import actions
from tasks.shared import concept as concept_module
from tasks.shared import constants
from tasks.shared import initializers
from tasks.shared import start_replay as start_replay_module
from tasks.shared import world as world_module

# start_state(physics, world, poser, random_state) sets the physics to a randomized start.
StartState = Callable[..., None]
# success_bonus(physics, steps_taken) is what a successful last step earns besides its reward.
SuccessBonus = Callable[..., float]


class ConceptTask(composer.Task):
    """Runs a `ConceptDefinition` as a dm_control composer task.

    Observations are the concept's state features (and, with `observe_world_state`, the whole
    `WorldState` as one flat `world_state` vector, which concept networks read); the action is the concept's action; rewards, episode
    ends and discounts are the definition's (discount 0 on success or failure, 1 on the time limit, which
    is a truncation). After each episode `outcome` says how it ended.
    """

    def __init__(self, definition: concept_module.ConceptDefinition, world: world_module.World,
                 start_state: StartState, observe_world_state: bool = False):
        self._definition = definition
        self._world = world
        self._start_state = start_state
        self._poser = initializers.ArmPoser(world)
        self._action_spec = definition.action_spec()
        self._check_action = actions.ActionCheck(self._action_spec)
        self.set_timesteps(control_timestep=constants.CONTROL_TIMESTEP,
                           physics_timestep=constants.PHYSICS_TIMESTEP)
        self._state = None
        self._context = None
        self._features = None
        self._steps_taken = 0
        self._outcome = None
        self._start_replay = None
        self._success_bonus = None
        self._bonus = 0.0  # What `success_bonus` added to the latest step's reward.
        self._task_observables = {}
        self._observe_world_state = observe_world_state
        names = list(definition.feature_sizes())
        if observe_world_state:
            names.append(world_module.WORLD_STATE_KEY)
        for name in names:
            obs = observable.Generic(lambda physics, name=name: self._features[name])
            obs.enabled = True
            self._task_observables[name] = obs

    @property
    def root_entity(self):
        return self._world.arena

    @property
    def world(self) -> world_module.World:
        return self._world

    @property
    def poser(self) -> initializers.ArmPoser:
        """The IK solver this task's start states use."""
        return self._poser

    @property
    def definition(self) -> concept_module.ConceptDefinition:
        return self._definition

    @property
    def task_observables(self):
        return self._task_observables

    @property
    def world_state(self) -> Optional[world_module.WorldState]:
        """The snapshot after the latest step or reset."""
        return self._state

    @property
    def context(self):
        return self._context

    @property
    def steps_taken(self) -> int:
        return self._steps_taken

    @property
    def outcome(self) -> Optional[concept_module.Outcome]:
        """How the current episode ended: success, the failure terminal that ended it, or the time limit."""
        return self._outcome

    def action_spec(self, physics):
        del physics  # Unused.
        return self._action_spec

    def after_compile(self, physics, random_state):
        del random_state  # Unused.
        self._world.bind(physics)
        check_model = getattr(self._start_state, 'check_model', None)
        if check_model is not None:  # Recorded starts: refused now, not at the reset that draws one.
            check_model(physics.model)
        initializers.set_props_apart_by_default(physics, self._world)
        self._observe(physics, begin=True)  # The observation updater reads shapes at compile time.

    @property
    def start_state(self) -> StartState:
        """What draws each episode's start: `start_state(physics, world, poser, random_state)`."""
        return self._start_state

    def set_start_state(self, start_state: StartState) -> None:
        """Draws the next episodes' starts with `start_state` instead (e.g. a concept network's
        hand-offs, made as the episode begins); `start_state` may call the one it replaces."""
        self._start_state = start_state

    @property
    def start_replay(self) -> Optional[start_replay_module.FailedStartReplay]:
        """The failed-start replay of a training environment, or None: the task's own starts."""
        return self._start_replay

    def replay_failed_starts(self, replay: Optional[start_replay_module.FailedStartReplay]) -> None:
        """Begins a share of the episodes from starts that failed (a training curriculum), or with None
        only from the task's own starts again."""
        self._start_replay = replay

    @property
    def success_bonus(self) -> Optional[SuccessBonus]:
        """What adds to the reward of a successful last step, or None: the definition's reward alone."""
        return self._success_bonus

    def set_success_bonus(self, success_bonus: Optional[SuccessBonus]) -> None:
        """Adds `success_bonus(physics, steps_taken)` to the reward of every successful last step (a
        training signal, e.g. `cnrl_suite.successor_bonus`); None takes it away."""
        self._success_bonus = success_bonus

    def episode_start_state(self) -> dict:
        """What the next episode's start depends on besides the random state, as named arrays: how
        the last episode ended and the failed-start replay's buffer (`FastEnvironment` saves it)."""
        arrays = {'outcome': np.array('' if self._outcome is None else self._outcome.value)}
        if self._start_replay is not None:
            arrays.update({f'start_replay/{k}': v for k, v in self._start_replay.state().items()})
        return arrays

    def set_episode_start_state(self, arrays) -> None:
        """Restores what `episode_start_state` returned."""
        outcome = str(arrays['outcome'])
        self._outcome = concept_module.Outcome(outcome) if outcome else None
        replay = {k[len('start_replay/'):]: v for k, v in arrays.items() if k.startswith('start_replay/')}
        if bool(replay) != (self._start_replay is not None):
            raise ValueError('the saved episode start and this task disagree on replaying failed starts')
        if replay:
            self._start_replay.set_state(replay)

    def initialize_episode(self, physics, random_state):
        draw = lambda: self._start_state(physics, self._world, self._poser, random_state)
        if self._start_replay is None:
            draw()
        else:
            self._start_replay.start(physics, random_state, self._outcome, draw)
        self._steps_taken = 0
        self._outcome = None
        self._observe(physics, begin=True)

    def before_step(self, physics, action, random_state):
        del random_state  # Unused.
        action = self._check_action(action)
        physics.data.ctrl[self._world.indices['ctrl_slice']] = self._definition.joint_velocities(action)

    def after_step(self, physics, random_state):
        del random_state  # Unused.
        self._steps_taken += 1
        self._observe(physics)
        self._outcome = self._definition.outcome(self._state, self._context, self._steps_taken)
        self._bonus = 0.0
        if self._success_bonus is not None and self._outcome is concept_module.Outcome.SUCCESS:
            self._bonus = float(self._success_bonus(physics, self._steps_taken))

    def _observe(self, physics, begin=False):
        self._state = self._world.snapshot(physics)
        if begin:
            self._context = self._definition.begin(self._state)
        self._features = self.features(self._state)

    def features(self, state):
        """The observation's arrays for `state`: the concept's features, then the flat world state if
        this task exposes it."""
        features = self._definition.features(state, self._context)
        if self._observe_world_state:
            features[world_module.WORLD_STATE_KEY] = world_module.flatten_world_state(state)
        return features

    def get_reward(self, physics):
        del physics  # Unused.
        reward = self._definition.reward(self._state, self._context, self._steps_taken - 1)
        return reward + self._bonus if self._bonus else reward

    def get_reward_spec(self):
        return None

    def should_terminate_episode(self, physics):
        del physics  # Unused.
        return self._outcome is not None

    def get_discount(self, physics):
        del physics  # Unused.
        if self._outcome is not None and self._outcome is not concept_module.Outcome.TIME_LIMIT:
            return 0.0
        return 1.0
