"""The recipes the shipped network was made with: one definition, read by `launch.reproduce` and by
`launch.ship_weights`, and checked against the shipped weights' provenance by a test.

A concept's recipe is its TRPO training run in its own task (the task's config changes, TRPO's, the
budget and the evaluations); Stack's also records its starts from the network first: the states in
which the network hands over to Stack, under the Orient and Lift trained before it, and its run is
then trained on at another seed (`STACK_FINE_TUNE`). The shipped Lift then replaces the one Stack's
starts were recorded under: the scripted Lift cloned where the network hands Lift over, with that
Lift's TRPO config and task changes (`LIFT_CLONE`), fine-tuned inside the network (`LIFT_IN_NETWORK`),
and again with reward terms for a centred, deep grasp (`LIFT_CENTRING`). A selector's recipe is its DQN
run over the frozen concepts, each selector after its children. Why each value is what it is is in docs/experiments.md.
"""

import dataclasses
from typing import Any, Mapping, Optional, Tuple

from agents.dqn import config as dqn_config
from cnrl_suite import library
from cnrl_suite.training import runs

STACK_HANDOFFS = 'stack_handoffs.npz'  # The file Stack's recorded starts go to, in a run's folder.


@dataclasses.dataclass(frozen=True)
class ConceptRecipe:
    """One control concept's TRPO run (`training.ConceptTrainingConfig`'s fields, and the shipped seed)."""
    concept: str
    steps: int = 1_000_000
    task_overrides: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    trpo_overrides: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    eval_every: int = 25
    eval_episodes: int = 20
    replay_failed_starts: float = 0.0
    # The share of starts replayed from the network's recorded hand-offs (Stack), or 0.
    recorded_start_share: float = 0.0
    shipped_seed: int = 0  # The seed of the shipped weights' run.

    def overrides(self, recorded_starts: Optional[str] = None) -> dict:
        """The task's config changes, with the recorded starts' file where the recipe replays them."""
        overrides = dict(self.task_overrides)
        if self.recorded_start_share:
            if not recorded_starts:
                raise ValueError(f'the {self.concept} recipe starts from recorded hand-offs: give their file')
            overrides.update(recorded_starts=recorded_starts, recorded_start_share=self.recorded_start_share)
        return overrides


@dataclasses.dataclass(frozen=True)
class FineTuneRecipe:
    """A concept's run trained on from its last checkpoint for `steps` more samples at a seed of its own,
    in the same task, TRPO config and evaluations (`train_concept --init-from RUN/trpo.npz`)."""
    concept: str
    steps: int
    shipped_seed: int


@dataclasses.dataclass(frozen=True)
class HandoffRecipe:
    """Recording a concept's starts from the network (`launch.handoffs --save-starts`)."""
    concept: str
    episodes: int
    task_episodes: int
    shipped_seed: int


@dataclasses.dataclass(frozen=True)
class CloneRecipe:
    """A scripted concept cloned into a TRPO policy (`training.ConceptCloningConfig`'s fields); its TRPO
    config and task changes are those of the concept's own recipe."""
    concept: str
    episodes: int
    network_handoffs: float
    eval_episodes: int
    shipped_seed: int


@dataclasses.dataclass(frozen=True)
class InNetworkRecipe:
    """Concepts fine-tuned inside the network (`in_network.InNetworkConfig`'s fields)."""
    concepts: Tuple[str, ...]
    rounds: int
    steps: int
    network_episodes: int
    network_seed: int
    shipped_seed: int
    eval_every: int = 25  # Each step's training evaluations: updates between them, and episodes.
    eval_episodes: int = 50
    # Changes to a concept's task config for these steps, over those it was trained with.
    task_changes: Mapping[str, Mapping[str, Any]] = dataclasses.field(default_factory=dict)


@dataclasses.dataclass(frozen=True)
class SelectorRecipe:
    """One selector's DQN run over frozen children (`training.SelectorTrainingConfig`'s fields)."""
    selector: str
    dqn: dqn_config.DQNConfig
    max_env_steps: int = runs.SELECTOR_BUDGET
    stop_at_target: bool = True


ORIENT = ConceptRecipe('orient', task_overrides=dict(d_max=0.12, turn_away_margin=10.0, misaligned_height=0.03))
LIFT = ConceptRecipe(
    'lift', eval_episodes=100, replay_failed_starts=0.3, shipped_seed=1,
    task_overrides=dict(alpha_p=1.0, alpha_h=0.5, w_p=0.2, w_h=0.8, cylinder_radius=0.04, touch_weight=0.0,
                        signed_finger_line=True),
    trpo_overrides=dict(scale_actions=True, initial_log_std=-1.0, value_time_limit=50, max_kl=0.02,
                        entropy_coeff=0.01))
STACK = ConceptRecipe('stack', recorded_start_share=0.5, task_overrides=dict(cube_pose_nearest_finger_line=True),
                      trpo_overrides=dict(value_time_limit=50), shipped_seed=2)
CONCEPTS = (ORIENT, LIFT, STACK)  # In the order their starts need.
STACK_STARTS = HandoffRecipe('stack', episodes=2000, task_episodes=20, shipped_seed=6000)
STACK_FINE_TUNE = FineTuneRecipe('stack', steps=500_000, shipped_seed=3)
# The shipped Lift: the scripted Lift's successful episodes from 600 of the network's hand-offs (under
# the Orient above), fitted; then 300,000 samples on live hand-offs, kept if the network (fixed rules,
# masks) succeeds in more of 1,000 episodes at seed 3000.
LIFT_CLONE = CloneRecipe('lift', episodes=600, network_handoffs=1.0, eval_episodes=200, shipped_seed=0)
LIFT_IN_NETWORK = InNetworkRecipe(('lift',), rounds=1, steps=300_000, network_episodes=1000, network_seed=3000,
                                  shipped_seed=0)
# Then 300,000 more there, its reward scaled down for a grasp off the prism's centre along its long axis
# and for one shallow in the hand (both falling to 0 at 4 cm, the prism's half-length), kept likewise:
# such grasps turn or drop the prism on the carry.
LIFT_CENTRING = InNetworkRecipe(('lift',), rounds=1, steps=300_000, network_episodes=1000, network_seed=3000,
                                shipped_seed=1,
                                task_changes={'lift': dict(long_axis_range=0.04, grasp_depth_range=0.04)})

# Grasp makes a few hundred decisions to its 95%, where DQN's paper settings (1,000 decisions before
# learning, exploration decayed over 10,000) would still be exploring: scaled to that budget.
GRASP_DQN = dataclasses.replace(dqn_config.DQNConfig(), learning_starts=100, epsilon_decay_steps=500,
                                target_update_period=100)
# The root: the same, and 4 gradient steps per decision.
ROOT_DQN = dataclasses.replace(GRASP_DQN, gradient_steps=4)
GRASP = SelectorRecipe(library.GRASP, GRASP_DQN)
ROOT = SelectorRecipe(library.ROOT, ROOT_DQN)
SELECTORS = (GRASP, ROOT)  # Each after its children.


def concept_recipe(concept: str) -> ConceptRecipe:
    for recipe in CONCEPTS:
        if recipe.concept == concept:
            return recipe
    raise ValueError(f'no recipe for {concept!r}; the recipes are {[r.concept for r in CONCEPTS]}')


def matches(recipe: ConceptRecipe, settings: Mapping[str, Any]) -> bool:
    """Whether a `train_concept` run's settings (its `progress.json`'s) are `recipe`'s, whatever its seed
    and wherever its recorded starts are. A fine-tuned run changes nothing of the TRPO config it starts
    from (whose own provenance names its recipe)."""
    overrides = dict(settings.get('overrides', {}))
    overrides.pop('recorded_starts', None)
    expected = dict(recipe.task_overrides)
    if recipe.recorded_start_share:
        expected['recorded_start_share'] = recipe.recorded_start_share
    trpo_overrides = {} if settings.get('init_from') else dict(recipe.trpo_overrides)
    return (settings.get('concept') == recipe.concept and overrides == expected
            and dict(settings.get('trpo_overrides', {})) == trpo_overrides
            and settings.get('replay_failed_starts', 0.0) == recipe.replay_failed_starts)
