"""The paper's two concept networks, ready-made: `flat` (one selector over five children) and
`multilevel` (a selector over Staging-1, Grasp, Staging-2 and Stack, Grasp over Orient and Lift)."""

from typing import Optional

from dm_env import specs
import numpy as np

from cnrl_suite import concepts
from cnrl_suite import finger_tuck
from cnrl_suite import network as network_module
from cnrl_suite import recovery as recovery_module
from cnrl_suite import scripted
from cnrl_suite import staging
from cnrl_suite import takeover as takeover_module
from cnrl_suite import transforms
from cnrl_suite import validity
from tasks import grasp as grasp_module
from tasks import grasp_and_stack
from tasks import lift
from tasks import orient
from tasks import stack
from tasks.shared import constants
from tasks.shared import geometry

NETWORKS = ('flat', 'multilevel')
CONCEPT_SOURCES = ('scripted', 'learned', 'mixed')
ROOT = 'grasp_and_stack'
FLAT_CHILDREN = ('staging_1', 'orient', 'lift', 'staging_2', 'stack')
MULTILEVEL_CHILDREN = ('staging_1', 'grasp', 'staging_2', 'stack')
GRASP_CHILDREN = ('orient', 'lift')
STAGING_CONCEPTS = ('staging_1', 'staging_2')  # The classical IK concepts every network has.
# The root's last two children with `recovery=True`, in this order.
RELEASE = recovery_module.ReleaseConcept.name
RESTACK = recovery_module.RestackConcept.name
RECOVERY_CONCEPTS = (RELEASE, RESTACK)  # Concepts that only win back what another concept lost.
GRASP = grasp_module.GraspConcept.name
# The selectors of each network, and the `build` keyword that gives each its policy.
SELECTOR_POLICY_KEYWORDS = {
    'flat': {ROOT: 'root_policy'},
    'multilevel': {ROOT: 'root_policy', GRASP: 'grasp_policy'},
}

_ORIENT = orient.OrientConcept()
_LIFT = lift.LiftConcept()
_FULL = grasp_and_stack.GraspAndStackConcept()
_NEAR_PRISM = 0.12  # Pinch point to prism within which the rules grasp rather than stage, metres.

# Validity regions: 'training' as each concept was trained; 'deployment' narrows where some may start.
REGIONS = ('deployment', 'training')
# Stack's task starts the prism's bottom 3-7 cm from the cube's top (start_height 5 cm, start_range 2 cm)
# and its recorded hand-offs at 4.5-5.2 cm; a trained root that skips Staging-2 hands it the prism up
# to 25 cm away, where it fails more often. Deployed, it may start within 8 cm, and run as trained.
STACK_START_DISTANCE = 0.08
DEPLOYMENT_START_CHANGES = {'stack': {'d_max': STACK_START_DISTANCE}}

# How the fingers hold the lifted prism in a network, from Staging-2's carry to Stack's end: 'moderate'
# (the default), each holding concept's own command, as Stack was trained (its task's
# `finger_close_command`, which Staging-2 shares), or 'firm', at the actuators' torque cap. The policies
# are unchanged either way; which does better depends on the Stack policy (docs/experiments.md,
# "Version 0.17").
GRIPS = ('moderate', 'firm')
HOLDING_CONCEPTS = ('staging_2', 'stack', RESTACK)  # The concepts whose fingers the firm grip sets.
# Where finger 2 is while the open hand comes down to the prism (`cnrl_suite.finger_tuck`): 'open' as every
# concept was trained, or 'tucked' in where the cube stands near the prism.
FINGER_2_POSITIONS = ('open', 'tucked')
TUCKING_CONCEPTS = ('staging_1', 'orient', 'lift')  # The concepts that tuck finger 2 in, when told.
# What follows a learned Orient that has not succeeded in time (`cnrl_suite.takeover`): 'none', it runs on
# to its step limit, or 'scripted', the scripted Orient takes over and the scripted Lift follows.
TAKEOVERS = ('none', 'scripted')


def staging_concepts():
    """Staging-1 and Staging-2: classical IK concepts in every network."""
    return [
        concepts.ControlConcept(staging.Staging1Concept(), scripted.Staging1Controller(),
                                state_transform=transforms.world_passthrough('staging_1'),
                                kind='classical'),
        concepts.ControlConcept(staging.Staging2Concept(), scripted.Staging2Controller(),
                                state_transform=transforms.world_passthrough('staging_2'),
                                kind='classical'),
    ]


def scripted_control_concepts():
    """Orient, Lift and Stack with IK-scripted policies over their own definitions."""
    return [
        concepts.ControlConcept(orient.OrientConcept(), scripted.ScriptedOrient(),
                                state_transform=transforms.world_passthrough('orient'), kind='scripted'),
        concepts.ControlConcept(lift.LiftConcept(), scripted.ScriptedLift(),
                                state_transform=transforms.world_passthrough('lift'), kind='scripted'),
        concepts.ControlConcept(stack.StackConcept(), scripted.ScriptedStack(),
                                state_transform=transforms.world_passthrough('stack'), kind='scripted'),
    ]


def control_concepts(source: str, regions: str = 'deployment', weights_dir: Optional[str] = None):
    """Orient, Lift and Stack from `source`, with their `regions` validity regions; learned ones from
    `weights_dir` (default the shipped weights, `learned.WEIGHTS_DIR`)."""
    if regions not in REGIONS:
        raise ValueError(f'unknown validity regions {regions!r}; valid choices are {", ".join(REGIONS)}')
    if source == 'scripted':
        out = scripted_control_concepts()
    elif source in ('learned', 'mixed'):
        from cnrl_suite import learned  # pylint: disable=g-import-not-at-top
        fallback = {c.name: c for c in scripted_control_concepts()} if source == 'mixed' else None
        out = learned.learned_control_concepts(weights_dir or learned.WEIGHTS_DIR, fallback=fallback)
    else:
        raise ValueError(f'unknown concept source {source!r}; valid sources are {", ".join(CONCEPT_SOURCES)}')
    if regions == 'deployment':
        for concept in out:
            if concept.name in DEPLOYMENT_START_CHANGES:
                concept.validity = validity.ValidityRegion(
                    concept.definition, start_changes=DEPLOYMENT_START_CHANGES[concept.name])
    return out


def hold_with(nodes, grip: str):
    """`nodes` with the holding concepts' fingers closing as `grip` (`GRIPS`) says."""
    if grip not in GRIPS:
        raise ValueError(f'unknown grip {grip!r}; valid grips are {", ".join(GRIPS)}')
    if grip == 'firm':
        for node in nodes:
            if node.name in HOLDING_CONCEPTS:
                node.action_transform = transforms.concept_action_with_grip(
                    node.definition, constants.FINGER_FULL_GRIP_COMMAND)
    return nodes


def with_finger_2(nodes, finger_2: str):
    """`nodes` with the concepts that bring the open hand to the prism tucking finger 2 in where the cube
    is near, if `finger_2` (`FINGER_2_POSITIONS`) is 'tucked'."""
    if finger_2 not in FINGER_2_POSITIONS:
        raise ValueError(f'unknown finger 2 position {finger_2!r}; valid positions are '
                         f'{", ".join(FINGER_2_POSITIONS)}')
    if finger_2 == 'open':
        return nodes
    return [finger_tuck.FingerTuckingConcept(node) if node.name in TUCKING_CONCEPTS else node for node in nodes]


def with_takeover(nodes, takeover: str, finger_2: str):
    """`nodes` with the learned Orient and Lift taken over by the scripted ones (given `finger_2`) where
    `takeover` (`TAKEOVERS`) is 'scripted'."""
    if takeover not in TAKEOVERS:
        raise ValueError(f'unknown takeover {takeover!r}; valid takeovers are {", ".join(TAKEOVERS)}')
    if takeover == 'none':
        return nodes
    by_name = {node.name: node for node in nodes}
    if any(by_name[name].kind != 'learned' for name in GRASP_CHILDREN):
        raise ValueError("takeover 'scripted' needs the learned Orient and Lift; this network has "
                         + ' and '.join(f'a {by_name[name].kind} {name}' for name in GRASP_CHILDREN))
    scripted_nodes = {n.name: n for n in with_finger_2(scripted_control_concepts(), finger_2)}
    orient_node, lift_node = takeover_module.taken_over(by_name['orient'], scripted_nodes['orient'],
                                                        by_name['lift'], scripted_nodes['lift'])
    replaced = {'orient': orient_node, 'lift': lift_node}
    return [replaced.get(node.name, node) for node in nodes]


def _first_legal(preferences, children, legal):
    for name in preferences:
        index = children.index(name)
        if legal[index]:
            return index
    return int(np.flatnonzero(legal)[0])


def _lifted(world):
    return _LIFT.succeeded(world, {})


def _stage_rule(children, grasp_names):
    """Rule for a root selector: stage the hand, grasp, stage the prism, stack."""
    def rule(world, legal):
        if _lifted(world):
            preferences = ('stack', 'staging_2') if _FULL.stage(world) == 3 else ('staging_2', 'stack')
        elif geometry.distance(world.pinch_pos, world.prism_pos) < _NEAR_PRISM:
            preferences = grasp_names(world) + ('staging_1',)
        else:
            preferences = ('staging_1',) + grasp_names(world)
        return _first_legal(preferences, children, legal)
    return rule


def _grasp_order(world):
    return ('lift', 'orient') if _ORIENT.succeeded(world, {}) else ('orient', 'lift')


def _recovery_first(children, rule):
    """`rule`, but Release wherever it may start (there no other child of the root may), else Restack
    wherever it may start (there Stack has just stalled)."""
    release, restack = children.index(RELEASE), children.index(RESTACK)

    def with_recovery(world, legal):
        for index in (release, restack):
            if legal[index]:
                return index
        return rule(world, legal)
    return with_recovery


def rule_selector(children, rule):
    return concepts.RuleSelector(rule, len(children))


def release_concept() -> concepts.ControlConcept:
    """Release (`cnrl_suite.recovery`): opens the hand over a prism tipped in it, so that it may stand
    again, or after a missed grasp, so that it may be grasped anew."""
    definition = recovery_module.ReleaseConcept()
    return concepts.ControlConcept(definition, recovery_module.ReleaseController(definition.config),
                                   state_transform=transforms.world_passthrough(RELEASE), kind='classical')


def restack_concept() -> concepts.ControlConcept:
    """Restack (`cnrl_suite.recovery`): lifts a prism Stack left on the cube unstacked and sets it down
    again over the cube's centre."""
    definition = recovery_module.RestackConcept()
    return concepts.ControlConcept(definition, scripted.RestackController(definition.config),
                                   state_transform=transforms.world_passthrough(RESTACK), kind='classical')


def recovery_concepts(control: list) -> list:
    """Release and Restack, with a learned Stack in `control` replaced by one that ends where it stalls
    (`recovery.StackEndingForRestack`), its policy and regions as they were. The scripted Stack, which
    sets the prism down slowly, is left as it is: ended so, a third of its runs stalled and the scripted
    network lost 14 episodes in 1,000 (docs/experiments.md, "Version 0.22")."""
    restack = restack_concept()
    for node in control:
        if node.name == stack.StackConcept.name and node.kind == 'learned':
            region = node.validity
            node.definition = recovery_module.StackEndingForRestack(node.definition.config, restack.definition)
            node.validity = validity.ValidityRegion(node.definition, start_changes=region.start_changes,
                                                    **region.changes)
    return [release_concept(), restack]


def root_children(network_name: str, recovery: bool = False) -> tuple:
    """The root selector's children in `network_name`, with Release and Restack last when `recovery`."""
    if network_name not in NETWORKS:
        raise ValueError(f'unknown network {network_name!r}; valid networks are {", ".join(NETWORKS)}')
    children = MULTILEVEL_CHILDREN if network_name == 'multilevel' else FLAT_CHILDREN
    return children + (RELEASE, RESTACK) if recovery else children


def _root_rule(children, grasp_names, recovery):
    rule = _stage_rule(children, grasp_names)
    return _recovery_first(children, rule) if recovery else rule


def _invalid_child(invalid_child, selector: str) -> str:
    """A selector's treatment of children outside their regions: one for all, or {selector: mode}."""
    if isinstance(invalid_child, str):
        return invalid_child
    return invalid_child.get(selector, 'mask')


def multilevel(concept_source: str = 'scripted', root_policy=None, grasp_policy=None,
               invalid_child='mask', regions='deployment', weights_dir: Optional[str] = None,
               recovery: bool = False, grip: str = 'moderate',
               finger_2: str = 'open', takeover: str = 'none') -> network_module.ConceptNetwork:
    """The paper's two-level network. Policies default to the fixed rules; `invalid_child` is 'mask'
    or 'noop' for both selectors, or {selector name: mode} (those left out mask); `regions` is
    'deployment' or 'training' (`REGIONS`); learned concepts come from `weights_dir` (default the
    shipped ones); `recovery` adds Release and Restack as the root's last children, which the rule
    chooses wherever they may start, ends Grasp where Release may start after a missed grasp and Stack
    where it stalls (`cnrl_suite.recovery`); `grip` is how Staging-2, Stack and Restack hold the prism
    (`GRIPS`); `finger_2` where finger 2 is while Staging-1, Orient and Lift bring the hand to the prism
    (`FINGER_2_POSITIONS`); `takeover` what follows a learned Orient that has not succeeded in time
    (`TAKEOVERS`)."""
    children = root_children('multilevel', recovery)
    grasp_policy = grasp_policy or rule_selector(
        GRASP_CHILDREN, lambda world, legal: _first_legal(_grasp_order(world), GRASP_CHILDREN, legal))
    root_policy = root_policy or rule_selector(children, _root_rule(children, lambda world: ('grasp',),
                                                                    recovery))
    control = control_concepts(concept_source, regions, weights_dir)
    recovery_nodes = recovery_concepts(control) if recovery else []
    # With Release, Grasp ends where Release may start, so that the root can choose it.
    grasp = (recovery_module.GraspEndingForRelease(recovery_nodes[0].definition) if recovery
             else grasp_module.GraspConcept())
    nodes = [
        concepts.SelectorConcept(grasp_and_stack.GraspAndStackConcept(), children, root_policy,
                                 invalid_child=_invalid_child(invalid_child, ROOT),
                                 state_transform=selector_state()),
        concepts.SelectorConcept(grasp, GRASP_CHILDREN, grasp_policy,
                                 invalid_child=_invalid_child(invalid_child, GRASP)),
        *staging_concepts(),
        *recovery_nodes,
        *control,
    ]
    return network_module.ConceptNetwork(ROOT, _deployed(nodes, grip, finger_2, takeover))


def _deployed(nodes, grip, finger_2, takeover):
    """`nodes` as deployed: the holding concepts' grip, then finger 2, then the takeover."""
    return with_takeover(with_finger_2(hold_with(nodes, grip), finger_2), takeover, finger_2)


def flat(concept_source: str = 'scripted', root_policy=None, invalid_child='mask',
         regions='deployment', weights_dir: Optional[str] = None,
         recovery: bool = False, grip: str = 'moderate',
         finger_2: str = 'open', takeover: str = 'none') -> network_module.ConceptNetwork:
    """The paper's single-level network: one selector over all five control concepts (and Release
    and Restack with `recovery`, the holding concepts' `grip`, `finger_2` and `takeover`, as in
    `multilevel`)."""
    children = root_children('flat', recovery)
    root_policy = root_policy or rule_selector(children, _root_rule(children, _grasp_order, recovery))
    control = control_concepts(concept_source, regions, weights_dir)
    nodes = [
        concepts.SelectorConcept(grasp_and_stack.GraspAndStackConcept(), children, root_policy,
                                 invalid_child=_invalid_child(invalid_child, ROOT),
                                 state_transform=selector_state()),
        *staging_concepts(),
        *(recovery_concepts(control) if recovery else []),
        *control,
    ]
    return network_module.ConceptNetwork(ROOT, _deployed(nodes, grip, finger_2, takeover))


def selector_state() -> transforms.Transformation:
    """The root selector's state: Table 1's selector features only (11 numbers)."""
    names = grasp_and_stack.SELECTOR_FEATURES
    sizes = _FULL.feature_sizes()
    size = sum(sizes[n] for n in names)

    def transform(world, context):
        features = _FULL.features(world, context)
        return np.concatenate([features[n] for n in names])
    return transforms.Transformation('selector_features', transform, transforms.WORLD_STATE_SPEC,
                                     specs.Array((size,), np.float64, 'selector_features'))


def policy_keyword(network_name: str, selector: str) -> str:
    """The `build` keyword argument that sets `selector`'s policy in `network_name`."""
    if network_name not in SELECTOR_POLICY_KEYWORDS:
        raise ValueError(f'unknown network {network_name!r}; valid networks are {", ".join(NETWORKS)}')
    keywords = SELECTOR_POLICY_KEYWORDS[network_name]
    if selector not in keywords:
        raise ValueError(f'the {network_name} network has no selector {selector!r}; its selectors are '
                         f'{", ".join(keywords)}')
    return keywords[selector]


def build(name: str, concept_source: str = 'scripted', **kwargs) -> network_module.ConceptNetwork:
    """`flat` or `multilevel` by name."""
    if name == 'flat':
        return flat(concept_source, **kwargs)
    if name == 'multilevel':
        return multilevel(concept_source, **kwargs)
    raise ValueError(f'unknown network {name!r}; valid networks are {", ".join(NETWORKS)}')
