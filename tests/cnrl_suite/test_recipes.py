"""The recipes are the shipped network's: every shipped concept's provenance is its recipe's run."""

import json
import os
import shlex

import pytest

from cnrl_suite import learned
from cnrl_suite import recipes
from cnrl_suite import training
from cnrl_suite.training import in_network
from launch import clone_concept
from launch import handoffs
from launch import train_concept


def _provenance(concept):
    with open(os.path.join(learned.WEIGHTS_DIR, f'{concept}.json')) as f:
        return json.load(f)


def _flags(command, parser):
    """A launcher command's flags; its `--init-from` (a run's checkpoint, not in the repository) is taken
    as written, not looked for."""
    words = shlex.split(command)[3:]
    init_from = None
    if '--init-from' in words:
        at = words.index('--init-from')
        init_from = words[at + 1]
        del words[at:at + 2]
    flags = parser.parse_args(words)
    if init_from is not None:
        flags.init_from = init_from
    return flags


def _check_recipe_run(provenance, recipe, steps, seed):
    (command,) = provenance['commands']
    flags = _flags(command, train_concept._parser())  # pylint: disable=protected-access
    assert (flags.concept, flags.steps, flags.seed) == (recipe.concept, steps, seed)
    assert (flags.eval_every, flags.eval_episodes) == (recipe.eval_every, recipe.eval_episodes)
    assert flags.replay_failed_starts == recipe.replay_failed_starts
    assert recipes.matches(recipe, dict(concept=flags.concept, overrides=provenance['overrides'],
                                        trpo_overrides=provenance['trpo_overrides'], init_from=flags.init_from,
                                        replay_failed_starts=flags.replay_failed_starts))
    return flags


def test_the_shipped_orient_was_trained_with_its_recipe():
    recipe = recipes.ORIENT
    provenance = _provenance('orient')
    _check_recipe_run(provenance, recipe, recipe.steps, recipe.shipped_seed)
    assert provenance['trpo_overrides'] == dict(recipe.trpo_overrides)


def test_the_shipped_stack_is_its_recipe_trained_on_with_the_fine_tuning_recipe():
    recipe, fine_tune = recipes.STACK, recipes.STACK_FINE_TUNE
    provenance = _provenance('stack')
    flags = _check_recipe_run(provenance, recipe, fine_tune.steps, fine_tune.shipped_seed)
    assert fine_tune.concept == 'stack' and provenance['trpo_overrides'] == {}  # The checkpoint's config.
    base = provenance['init_from_provenance']
    base_flags = _check_recipe_run(base, recipe, recipe.steps, recipe.shipped_seed)
    assert flags.init_from == provenance['init_from'] == os.path.join(base_flags.out, 'trpo.npz')
    assert base['trpo_overrides'] == dict(recipe.trpo_overrides)
    assert provenance['overrides'] == base['overrides'] == recipe.overrides(base['overrides']['recorded_starts'])
    assert 'init_from' not in base and provenance['recipe'] == base['recipe'] == 'stack'


def _check_in_network_step(provenance, recipe):
    """`provenance` is the in-network step of `recipe`: its `train_concept(...)` call, as Python."""
    (command,) = provenance['commands']
    config, seed = eval(command, {'train_concept': lambda config, seed: (config, seed),  # pylint: disable=eval-used
                                  'ConceptTrainingConfig': training.ConceptTrainingConfig})
    assert recipe.concepts == ('lift',) and recipe.rounds == 1
    assert seed == in_network.step_seed(recipe.shipped_seed, 0, 'lift')
    assert (config.concept, config.steps, config.network_handoffs) == ('lift', recipe.steps, 1.0)
    assert (config.eval_every, config.eval_episodes) == (recipe.eval_every, recipe.eval_episodes)
    overrides = dict(recipes.LIFT.task_overrides, **recipe.task_changes.get('lift', {}))
    assert dict(config.task_overrides) == overrides == provenance['overrides']
    assert config.init_from == provenance['init_from'] and config.handoff_weights == os.path.dirname(config.init_from)


def test_the_shipped_lift_is_the_clone_recipe_fine_tuned_with_the_in_network_recipes():
    centring = _provenance('lift')
    _check_in_network_step(centring, recipes.LIFT_CENTRING)
    assert recipes.LIFT_CENTRING.task_changes == {'lift': dict(long_axis_range=0.04, grasp_depth_range=0.04)}
    provenance = centring['init_from_provenance']
    _check_in_network_step(provenance, recipes.LIFT_IN_NETWORK)
    assert recipes.LIFT_IN_NETWORK.task_changes == {}

    clone = provenance['init_from_provenance']
    (clone_command,) = clone['commands']
    flags = _flags(clone_command, clone_concept._parser())  # pylint: disable=protected-access
    clone_recipe = recipes.LIFT_CLONE
    assert (flags.concept, flags.episodes, flags.seed, flags.network_handoffs, flags.eval_episodes) == (
        clone_recipe.concept, clone_recipe.episodes, clone_recipe.shipped_seed, clone_recipe.network_handoffs,
        clone_recipe.eval_episodes)
    assert clone['settings']['trpo_overrides'] == dict(recipes.LIFT.trpo_overrides)  # The Lift recipe's config.
    assert clone['overrides'] == dict(recipes.LIFT.task_overrides)


def test_the_shipped_stack_starts_were_recorded_with_the_hand_off_recipe():
    (command,) = _provenance('stack')['recorded_starts_commands']
    flags = _flags(command, handoffs._parser())  # pylint: disable=protected-access
    recipe = recipes.STACK_STARTS
    assert (flags.concept, flags.episodes, flags.task_episodes, flags.seed) == (
        recipe.concept, recipe.episodes, recipe.task_episodes, recipe.shipped_seed)


def test_a_fine_tuned_run_matches_with_the_config_of_its_checkpoint():
    settings = dict(concept='lift', overrides=dict(recipes.LIFT.task_overrides), replay_failed_starts=0.3)
    assert recipes.matches(recipes.LIFT, dict(settings, trpo_overrides=dict(recipes.LIFT.trpo_overrides)))
    assert not recipes.matches(recipes.LIFT, settings)  # From nothing, the paper's TRPO: not the recipe.
    assert recipes.matches(recipes.LIFT, dict(settings, init_from='runs/lift-1/trpo.npz'))
    assert not recipes.matches(recipes.LIFT, dict(settings, init_from='runs/lift-1/trpo.npz',
                                                  trpo_overrides=dict(max_kl=0.05)))


def test_a_run_with_other_settings_does_not_match():
    settings = dict(concept='orient', overrides=dict(recipes.ORIENT.task_overrides, d_max=0.2))
    assert not recipes.matches(recipes.ORIENT, settings)
    assert not recipes.matches(recipes.LIFT, dict(concept='orient'))
    with pytest.raises(ValueError, match='starts from recorded hand-offs'):
        recipes.STACK.overrides()
    with pytest.raises(ValueError, match="no recipe for 'pour'"):
        recipes.concept_recipe('pour')
