"""Building a concept network checks it: every malformed network raises an error naming the nodes."""

from dm_env import specs
import numpy as np
import pytest

from cnrl_suite import concepts
from cnrl_suite import errors
from cnrl_suite import library
from cnrl_suite import network
from cnrl_suite import transforms
from tasks import grasp_and_stack
from tasks import orient


class _Constant:
    """A control policy returning zeros of a given size."""

    def __init__(self, size, observation_size=None):
        self.action_spec = specs.Array((size,), np.float64)
        if observation_size is not None:
            self.observation_spec = specs.Array((observation_size,), np.float64)

    def __call__(self, state):
        return np.zeros(self.action_spec.shape)


def _selector(name, children, num_actions=None):
    policy = concepts.RuleSelector(lambda world, legal: 0, num_actions or len(children))
    return concepts.SelectorConcept(grasp_and_stack.GraspAndStackConcept(), children, policy, name=name)


def _orient(name='orient', policy=None):
    return concepts.ControlConcept(orient.OrientConcept(), policy or _Constant(6, 32), name=name)


def test_the_papers_networks_build():
    flat = library.build('flat')
    multilevel = library.build('multilevel')
    assert flat[flat.root].children == library.FLAT_CHILDREN
    assert multilevel['grasp'].children == ('orient', 'lift')
    assert ('grasp_and_stack', 'grasp', 'lift') in multilevel.paths()


def test_invalid_child_treatment_per_selector():
    both = library.build('multilevel', invalid_child='noop')
    assert (both[library.ROOT].invalid_child, both['grasp'].invalid_child) == ('noop', 'noop')
    grasp_only = library.build('multilevel', invalid_child={'grasp': 'noop'})
    assert (grasp_only[library.ROOT].invalid_child, grasp_only['grasp'].invalid_child) == ('mask', 'noop')
    assert library.policy_keyword('multilevel', 'grasp') == 'grasp_policy'
    with pytest.raises(ValueError, match="the flat network has no selector 'grasp'"):
        library.policy_keyword('flat', 'grasp')


def test_unknown_network_and_source():
    with pytest.raises(ValueError, match="unknown network 'deep'.*flat, multilevel"):
        library.build('deep')
    with pytest.raises(ValueError, match="unknown concept source 'dreamed'"):
        library.build('flat', 'dreamed')


def test_cycle_names_its_nodes():
    with pytest.raises(errors.CycleError, match='a -> b -> a'):
        network.ConceptNetwork('a', [_selector('a', ['b']), _selector('b', ['a'])])


def test_missing_child():
    with pytest.raises(errors.MissingChildError, match=r"selector 'root' has children \['lift'\]"):
        network.ConceptNetwork('root', [_selector('root', ['orient', 'lift']), _orient()])


def test_duplicate_names():
    with pytest.raises(errors.DuplicateNameError, match="two concepts are named 'orient'"):
        network.ConceptNetwork('root', [_selector('root', ['orient']), _orient(), _orient()])


def test_unreachable_concept():
    with pytest.raises(errors.ConceptNetworkError, match=r"\['spare'\] cannot be reached"):
        network.ConceptNetwork('root', [_selector('root', ['orient']), _orient(), _orient('spare')])


def test_root_must_be_a_selector():
    with pytest.raises(errors.ConceptNetworkError, match="root 'orient' must be a selector"):
        network.ConceptNetwork('orient', [_orient()])


def test_selector_policy_must_cover_its_children():
    with pytest.raises(errors.SpecMismatchError, match="'root' has 1 children but its policy has 3"):
        network.ConceptNetwork('root', [_selector('root', ['orient'], num_actions=3), _orient()])


def test_policy_action_must_fit_the_action_transform():
    with pytest.raises(errors.SpecMismatchError, match=r"concept 'orient': its policy produces array\(5,\)"):
        network.ConceptNetwork('root', [_selector('root', ['orient']), _orient(policy=_Constant(5, 32))])


def test_state_transform_must_fit_the_policy():
    with pytest.raises(errors.SpecMismatchError, match=r"orient_state\(32,\).*array\(30,\)"):
        network.ConceptNetwork('root', [_selector('root', ['orient']), _orient(policy=_Constant(6, 30))])


def test_transform_chains_check_specs():
    to_three = transforms.Transformation('to_three', lambda x: x[:3], specs.Array((5,), np.float64),
                                         specs.Array((3,), np.float64))
    doubled = transforms.Transformation('double', lambda x: 2 * x, specs.Array((3,), np.float64),
                                        specs.Array((3,), np.float64))
    chained = to_three.then(doubled)
    np.testing.assert_array_equal(chained(np.arange(5.)), [0., 2., 4.])
    with pytest.raises(errors.SpecMismatchError, match="'double' produces array\\(3,\\).*'to_three' expects"):
        doubled.then(to_three)


def test_unknown_concept_lookup():
    with pytest.raises(errors.UnknownConceptError, match="no concept 'pour'"):
        library.build('flat')['pour']


def test_invalid_child_option_is_checked():
    with pytest.raises(ValueError, match='`invalid_child` must be "mask" or "noop"'):
        concepts.SelectorConcept(grasp_and_stack.GraspAndStackConcept(), ['orient'], invalid_child='skip')
