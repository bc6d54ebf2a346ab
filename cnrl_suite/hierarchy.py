"""The hierarchical environment loop: a concept network acting in the grasp-and-stack task.

A stack of activations runs from the root selector down to one control concept. Each environment step
the control concept at the top acts; then, from the top down, every activation checks its end: success,
leaving its validity region, or its step limit. An ended activation is popped with everything above it,
and its parent selector picks again at the next step, seeing the new state and the reward it gathered
meanwhile. `SelectorEnvironment` exposes one selector's decisions as a `dm_env.Environment` (an SMDP),
so any dm_env agent can train that selector over frozen children.
"""

import dataclasses
import time
from typing import Dict, List, Optional, Tuple

import dm_env
from dm_env import specs
import numpy as np

import tasks
from tasks.shared import concept as concept_module
from tasks.shared import world as world_module

Outcome = concept_module.Outcome
DEFAULT_SELECTOR_GAMMA = 0.98  # The paper's DQN gamma, per environment step in the SMDP discount.


@dataclasses.dataclass
class Activation:
    """One running concept: its node, what it remembers, and, for a selector, its current decision."""
    node: object
    context: dict
    steps: int = 0
    child: Optional[int] = None  # Selectors: index of the running child.
    outside_region: bool = False  # Chosen outside its validity region (the no-op variant).
    decision_reward: float = 0.0  # Selectors: discounted reward since the last decision.
    decision_discount: float = 1.0  # Selectors: gamma ** (steps since the last decision).


@dataclasses.dataclass
class Decision:
    step: int
    selector: str
    choice: str
    index: int
    scores: np.ndarray
    legal: np.ndarray


@dataclasses.dataclass
class Termination:
    step: int
    concept: str
    reason: Outcome
    steps: int  # How many environment steps the activation ran.
    # A concept below the root cut short by the environment's episode end (its reason is the episode's).
    episode_end: bool = False
    # The measured quantities behind the reason, e.g. "tilt 17.2 degrees > 15 degrees" ('' for a success).
    detail: str = ''

    @property
    def how(self) -> str:
        """How it ended, in words for logs: the reason, or the episode's reason when that cut it short."""
        return f"the episode's {self.reason.value}" if self.episode_end else self.reason.value

    @property
    def description(self) -> str:
        """`how` with what was measured: "prism_tipped (tilt 17.2 degrees > 15 degrees)"."""
        return f'{self.how} ({self.detail})' if self.detail else self.how


@dataclasses.dataclass
class StepRecord:
    """What the trace keeps of one environment step."""
    step: int
    sim_time: float  # Seconds since the episode began.
    path: Tuple[str, ...]  # Active concepts, root first.
    action: np.ndarray  # The nine joint velocities sent.
    rewards: Dict[str, float]  # Each active selector's reward for this step.
    terminations: List[Termination]


@dataclasses.dataclass
class EpisodeSummary:
    success: bool
    outcome: Outcome
    env_steps: int
    decisions: Dict[str, int]
    activations: Dict[str, int]
    concept_steps: Dict[str, int]
    episode_return: float


class HierarchicalLoop:
    """Runs a concept network on an environment whose observations carry the `world_state`.

    Args:
      network: a `ConceptNetwork`.
      environment: defaults to `tasks.load('grasp_and_stack', seed)`.
      seed: for the default environment.
      selector_gamma: the per-step discount of every selector's SMDP.
      invalid_choice_penalty: in the no-op variant, what choosing a child outside its region costs the
        selector, as a share of the selector's best step reward (its definition's `reward_bounds`).
        0 is the paper's: the no-op step's discount alone, which costs the choice only 1 - gamma of its
        value.
      logger: optional object with `write(dict)`, told of every step, decision and episode end, and of
        ends between steps (a selector with no valid child).
      keep_trace: keep per-step records (for the timeline and tests); off saves memory in training.
    """

    def __init__(self, network, environment=None, seed=None, selector_gamma=DEFAULT_SELECTOR_GAMMA,
                 logger=None, keep_trace=True, invalid_choice_penalty=0.0):
        if not invalid_choice_penalty >= 0:
            raise ValueError(f'invalid_choice_penalty must be 0 or more, got {invalid_choice_penalty}')
        self.network = network
        self.invalid_choice_penalty = invalid_choice_penalty
        self.environment = environment if environment is not None else tasks.load('grasp_and_stack', seed)
        self.selector_gamma = selector_gamma
        self.logger = logger
        self.keep_trace = keep_trace
        self.env_steps = 0  # Every environment transition this loop made, across episodes.
        self.decisions = {s.name: 0 for s in network.selectors}  # Every decision, by selector.
        self.episodes = 0
        # Seconds in the environment's steps and resets, and in the control concepts' policies, across
        # episodes: what is left of a run's time is the loop's own Python and the selectors'.
        self.timing = {'environment_seconds': 0.0, 'concept_seconds': 0.0}
        self._stack: List[Activation] = []
        self._timestep = None
        self.world = None
        self.trace: List[StepRecord] = []
        self.decision_log: List[Decision] = []
        self._episode_over = True
        self.last_terminations: List[Termination] = []  # Every end during the latest advance.

    # Episode control.
    def reset(self):
        """Starts an episode: resets the environment and activates the root."""
        start = time.perf_counter()
        self._timestep = self.environment.reset()
        self.timing['environment_seconds'] += time.perf_counter() - start
        self._start_time = float(self.environment.physics.data.time)  # Resets settle for a few ms.
        self.world = world_module.world_state_from_observation(self._timestep.observation)
        for node in self.network.nodes.values():
            begin_episode = getattr(node, 'begin_episode', None)  # Nodes that remember across activations.
            if begin_episode is not None:
                begin_episode()
        root = self.network[self.network.root]
        self._stack = [Activation(root, root.begin(self.world))]
        self.trace, self.decision_log = [], []
        self._episode_step = 0
        self._episode_return = 0.0
        self._activations = {}
        self._concept_steps = {}
        self._episode_decisions = {name: 0 for name in self.decisions}
        self._episode_over = False
        self._outcome = None
        self._count_activation(root.name)
        return self._timestep

    @property
    def episode_over(self) -> bool:
        return self._episode_over

    @property
    def outcome(self) -> Optional[Outcome]:
        return self._outcome

    @property
    def active_path(self) -> Tuple[str, ...]:
        return tuple(a.node.name for a in self._stack)

    def pending_selector(self) -> Optional[Activation]:
        """The selector at the top of the stack if it has no running child, else None."""
        if self._episode_over or not self._stack:
            return None
        top = self._stack[-1]
        if top.outside_region:
            return None  # Chosen outside its region (no-op variant): it answers with a no-op step.
        return top if top.node.is_selector and top.child is None else None

    def legal_actions(self, activation: Activation) -> np.ndarray:
        """1.0 for each child that may start in the current state (all, in the no-op variant)."""
        node = activation.node
        if node.invalid_child == 'noop':
            return np.ones(node.num_children, dtype=np.float32)
        return np.array([self.can_start(self.network[c]) for c in node.children], dtype=np.float32)

    def can_start(self, node) -> bool:
        """Whether `node` may start now: inside its validity region and short of its goal, and, for a
        selector, with some child that may start (else it would end at once, taking no step)."""
        if not node.validity.can_start(self.world):
            return False
        if node.is_selector and node.invalid_child == 'mask':
            return any(self.can_start(self.network[c]) for c in node.children)
        return True

    def selector_state(self, activation: Activation) -> np.ndarray:
        return activation.node.state(self.world, activation.context)

    # Advancing.
    def decide(self, index: int, scores=None):
        """Applies a decision of the pending selector: activates child `index`."""
        top = self.pending_selector()
        if top is None:
            raise RuntimeError('no selector is waiting for a decision')
        node = top.node
        if not 0 <= index < node.num_children:
            raise ValueError(f'selector {node.name!r} has {node.num_children} children; got choice {index}')
        legal = self.legal_actions(top)
        if not legal[index]:
            raise ValueError(f'selector {node.name!r} chose {node.children[index]!r}, which is masked out '
                             f'here (legal: {legal.tolist()})')
        child = self.network[node.children[index]]
        outside = node.invalid_child == 'noop' and not self.can_start(child)
        top.child = index
        # A choice outside the child's region costs its penalty at once (none, the paper's, by default).
        penalty = self.invalid_choice_penalty * node.definition.reward_bounds()[1]
        top.decision_reward = -penalty if outside else 0.0
        top.decision_discount = 1.0
        self.decisions[node.name] += 1
        self._episode_decisions[node.name] += 1
        scores = np.zeros(node.num_children) if scores is None else np.asarray(scores, dtype=np.float64)
        decision = Decision(self._episode_step, node.name, child.name, index, scores, legal)
        if self.keep_trace:
            self.decision_log.append(decision)
        self._write(kind='decision', decision=decision, path=self.active_path)
        self._stack.append(Activation(child, child.begin(self.world), outside_region=outside))
        self._count_activation(child.name)

    def advance(self, stop_at: Optional[str] = None, max_steps: Optional[int] = None,
                until_started: Optional[str] = None) -> str:
        """Runs the network until `stop_at` (a selector's name) must decide, or the episode ends.

        Selectors other than `stop_at` decide with their own policies. Returns 'decision' when `stop_at`
        waits for a decision, 'ended' when an activation of `stop_at` has just ended, 'started' when a
        selector has just started `until_started` inside its region (before its first step), 'episode_end', or 'paused'
        after `max_steps` environment steps.
        """
        self.last_terminations = []
        steps = 0
        while True:
            if max_steps is not None and steps >= max_steps and not self._episode_over:
                return 'paused'
            if self._episode_over:
                return 'episode_end'
            top = self.pending_selector()
            if top is not None:
                legal = self.legal_actions(top)
                if not legal.any():
                    ended = self._end_activations(len(self._stack) - 1, Outcome.NO_VALID_CHILD,
                                                  detail=self._end_detail(top, Outcome.NO_VALID_CHILD))
                    self._write(kind='terminations', step=self._episode_step, terminations=ended)
                    if self._episode_over:
                        self._finish_episode()
                    if self._ended(stop_at):
                        return 'ended'
                    continue
                if top.node.name == stop_at:
                    return 'decision'
                index, scores = top.node.policy.select(self.selector_state(top), legal, world=self.world)
                self.decide(int(index), scores)
                started = self._stack[-1]
                if started.node.name == until_started and not started.outside_region:
                    return 'started'
                continue
            self._env_step()
            steps += 1
            if self._ended(stop_at):
                return 'ended'

    def _ended(self, name: Optional[str]) -> bool:
        """Whether an activation of `name` ended during the latest advance."""
        return any(t.concept == name for t in self.last_terminations)

    def run_episode(self) -> EpisodeSummary:
        """Resets and runs one whole episode with every selector's own policy."""
        self.reset()
        self.advance()
        return self.summary()

    def summary(self) -> EpisodeSummary:
        return EpisodeSummary(
            success=self._outcome is Outcome.SUCCESS, outcome=self._outcome,
            env_steps=self._episode_step, decisions=dict(self._episode_decisions),
            activations=dict(self._activations), concept_steps=dict(self._concept_steps),
            episode_return=self._episode_return)

    # Internals.
    def _env_step(self):
        leaf = self._stack[-1]
        start = time.perf_counter()
        if leaf.outside_region:
            action = np.zeros(self.environment.action_spec().shape)  # The paper's no-op.
        else:
            action = leaf.node.act(self.world, leaf.context)
        acted = time.perf_counter()
        self._timestep = self.environment.step(action)
        self.timing['concept_seconds'] += acted - start
        self.timing['environment_seconds'] += time.perf_counter() - acted
        self.world = world_module.world_state_from_observation(self._timestep.observation)
        self._episode_step += 1
        self.env_steps += 1
        env_reward = float(self._timestep.reward)
        self._episode_return += env_reward
        rewards = {}
        for depth, activation in enumerate(self._stack):
            activation.steps += 1
            name = activation.node.name
            self._concept_steps[name] = self._concept_steps.get(name, 0) + 1
            if activation.node.is_selector:
                reward = env_reward if depth == 0 else activation.node.definition.reward(
                    self.world, activation.context, activation.steps - 1)
                rewards[name] = reward
                activation.decision_reward += activation.decision_discount * reward
                activation.decision_discount *= self.selector_gamma
        path = self.active_path
        terminations = self._check_terminations()
        if self._timestep.last():
            self._episode_over = True
            self._outcome = self.environment.task.outcome  # A ConceptTask says how its episode ended.
            # Every activation still running ends with it: a time limit names the concepts it cut short.
            terminations.extend(self._end_activations(0, self._outcome, by_episode_end=True,
                                                      detail=self._episode_end_detail()))
        sim_time = float(self.environment.physics.data.time) - self._start_time
        record = StepRecord(self._episode_step, sim_time, path, action, rewards, terminations)
        if self.keep_trace:
            self.trace.append(record)
        self._write(kind='step', record=record, world=self.world)
        if self._episode_over:
            self._finish_episode()

    def _finish_episode(self):
        self.episodes += 1
        self._write(kind='episode', summary=self.summary())

    def _check_terminations(self) -> List[Termination]:
        """Ends, from the root's children down, the first activation whose end condition holds."""
        for depth in range(1, len(self._stack)):
            activation = self._stack[depth]
            reason = self._end_reason(activation)
            if reason is not None:
                return self._end_activations(depth, reason, detail=self._end_detail(activation, reason))
        return []

    def _end_detail(self, activation: Activation, reason: Outcome) -> str:
        """The measured quantities behind `activation`'s end for `reason`, in words."""
        node = activation.node
        if reason is Outcome.TIME_LIMIT:
            return str(concept_module.Measurement('steps', activation.steps, '>=', node.step_limit))
        if reason is Outcome.CHOSEN_OUTSIDE_REGION:  # Why it could not start (when chosen, mostly).
            return node.validity.start_refusal(self.world) or ''
        if reason is Outcome.NO_VALID_CHILD:
            return '; '.join(f'{child}: {self._start_refusal(self.network[child])}' for child in node.children)
        if reason is Outcome.SUCCESS:
            return ''
        return ' and '.join(str(m) for m in node.validity.measure(reason, self.world, activation.context))

    def _start_refusal(self, node) -> str:
        """Why `node` may not start now, in words."""
        refusal = node.validity.start_refusal(self.world)
        if refusal is None and node.is_selector and not self.can_start(node):
            return 'no child may start'
        return refusal or 'may start'

    def _episode_end_detail(self) -> str:
        """The measured quantities behind the environment's episode end."""
        task, outcome = self.environment.task, self._outcome
        if outcome is Outcome.TIME_LIMIT:
            return str(concept_module.Measurement('steps', task.steps_taken, '>=', task.definition.step_limit))
        if outcome is Outcome.SUCCESS:
            return ''
        return ' and '.join(str(m) for m in task.definition.measure(outcome, self.world, task.context))

    def _end_reason(self, activation: Activation) -> Optional[Outcome]:
        if activation.outside_region:
            return Outcome.CHOSEN_OUTSIDE_REGION
        node = activation.node
        if node.definition.succeeded(self.world, activation.context):
            return Outcome.SUCCESS
        exit_reason = node.validity.exit_reason(self.world, activation.context)
        if exit_reason is not None:
            return exit_reason
        if activation.steps >= node.step_limit:
            return Outcome.TIME_LIMIT
        return None

    def _end_activations(self, depth: int, reason: Outcome, by_episode_end: bool = False,
                         detail: str = '') -> List[Termination]:
        """Pops the activation at `depth` and all above it; its parent will pick again. With
        `by_episode_end` the environment's episode ended them (`depth` 0, `reason` its outcome).
        `detail` is what was measured; those above the one at `depth` that did not succeed say whose
        end it was."""
        ended = []
        for activation in reversed(self._stack[depth:]):
            # Those above the one that ended go with it, as successes if they had reached their goal.
            above = activation is not self._stack[depth]
            own = reason
            if above and activation.node.definition.succeeded(self.world, activation.context):
                own = Outcome.SUCCESS
            own_detail = detail
            if own is Outcome.SUCCESS:
                own_detail = ''
            elif above and detail and not by_episode_end:
                own_detail = f"{self._stack[depth].node.name}'s: {detail}"
            ended.append(Termination(self._episode_step, activation.node.name, own, activation.steps,
                                     episode_end=by_episode_end and above, detail=own_detail))
        self.last_terminations.extend(ended)
        del self._stack[depth:]
        if self._stack:
            self._stack[-1].child = None
        else:
            self._episode_over = True
            self._outcome = reason
        return ended

    def _count_activation(self, name):
        self._activations[name] = self._activations.get(name, 0) + 1

    def _write(self, **event):
        if self.logger is not None:
            self.logger.write(event)


class Loggers:
    """Several loop loggers told of the same events, in order (a timeline and a video of one run)."""

    def __init__(self, loggers):
        self.loggers = list(loggers)

    def write(self, event):
        for logger in self.loggers:
            logger.write(event)


def skip_starts(environment, count: int) -> None:
    """Draws `count` episode starts of `environment` without running them.

    A start is drawn from the task's random state alone (every reset begins from MuJoCo's reset
    data), so after this the next reset draws the start that episode `count` of a run has.
    """
    for _ in range(count):
        environment.reset()


def loop_at_episode(network, seed: int, first_episode: int = 0) -> HierarchicalLoop:
    """A loop of `network` on the full task seeded with `seed` whose next episode is episode
    `first_episode` of an evaluation at that seed (the starts before it drawn, not run), ready to be
    recorded or rendered."""
    if first_episode < 0:
        raise ValueError(f'`first_episode` must be 0 or more, got {first_episode}')
    environment = tasks.load('grasp_and_stack', seed=seed)
    skip_starts(environment, first_episode)
    return HierarchicalLoop(network, environment, keep_trace=False)


class SelectorEnvironment(dm_env.Environment):
    """One selector's decision process as a dm_env environment: the SMDP a selector agent trains in.

    The action is a child index; the observation holds the selector's state and a `legal_actions`
    mask; the reward is the selector's reward gathered (discounted by gamma per step) while the child
    ran; the discount is gamma ** (steps the child ran), or 0 when the selector's episode terminates.
    For the root an episode is an environment episode; for a nested selector it is one activation of
    it, from its parent's choice to its end. Every other selector acts with its own policy.
    """

    def __init__(self, loop: HierarchicalLoop, selector: Optional[str] = None):
        self.loop = loop
        self.selector = selector or loop.network.root
        node = loop.network[self.selector]
        if not node.is_selector:
            raise ValueError(f'{self.selector!r} is not a selector')
        self._node = node
        self._activation = None
        self._reset_next_step = True

    def _observation(self):
        activation = self.loop.pending_selector()
        return {'state': self.loop.selector_state(activation).astype(np.float64),
                'legal_actions': self.loop.legal_actions(activation)}

    def _advance_to_decision(self):
        """Runs other selectors until this one must decide, starting episodes as needed."""
        while True:
            if self.loop.episode_over:
                self.loop.reset()
            if self.loop.advance(stop_at=self.selector) == 'decision':
                self._activation = self.loop.pending_selector()
                return

    def reset(self):
        if self.selector == self.loop.network.root or self.loop.episode_over:
            self.loop.reset()
        self._advance_to_decision()
        self._reset_next_step = False
        return dm_env.restart(self._observation())

    def step(self, action):
        if self._reset_next_step:
            return self.reset()
        index = int(np.asarray(action).reshape(()))
        self.loop.decide(index)
        activation = self._activation
        result = self.loop.advance(stop_at=self.selector)
        reward, discount = activation.decision_reward, activation.decision_discount
        if result == 'decision':
            return dm_env.transition(reward, self._observation(), discount)
        self._reset_next_step = True
        ended = [t for t in self.loop.last_terminations if t.concept == self.selector]
        reason = ended[-1].reason if ended else self.loop.outcome
        observation = {'state': activation.node.state(self.loop.world, activation.context),
                       'legal_actions': self.loop.legal_actions(activation)}
        if reason in (Outcome.TIME_LIMIT, None) and observation['legal_actions'].any():
            return dm_env.truncation(reward, observation, discount)  # Bootstraps from the last state.
        return dm_env.termination(reward, observation)

    def observation_spec(self):
        size = self._node.state_transform.output_spec.shape
        return {'state': specs.Array(size, np.float64, 'state'),
                'legal_actions': specs.BoundedArray((self._node.num_children,), np.float32, 0., 1.,
                                                    'legal_actions')}

    def action_spec(self):
        return specs.DiscreteArray(self._node.num_children, name='child')

    def reward_spec(self):
        return specs.Array((), np.float64, 'reward')

    def discount_spec(self):
        return specs.BoundedArray((), np.float64, 0., 1., 'discount')
