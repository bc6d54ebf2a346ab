"""A concept network: a directed acyclic graph of concepts under one root selector, checked when built."""

from typing import Dict, Sequence

from cnrl_suite import errors
from cnrl_suite import transforms


class ConceptNetwork:
    """Concepts by name, the root's name, and the checks that make the graph runnable.

    Building one raises, naming the nodes involved, on: duplicate names, a child that is not in the
    network, a cycle, a node that the root cannot reach, a selector policy whose number of actions is
    not its number of children, and a spec that does not fit what it feeds (state transform to policy,
    policy to action transform, action transform to the nine joint velocities).
    """

    def __init__(self, root: str, nodes: Sequence):
        self.nodes: Dict[str, object] = {}
        for node in nodes:
            if node.name in self.nodes:
                raise errors.DuplicateNameError(f'two concepts are named {node.name!r}')
            self.nodes[node.name] = node
        if root not in self.nodes:
            raise errors.MissingChildError(f'root {root!r} is not among the concepts {sorted(self.nodes)}')
        if not self.nodes[root].is_selector:
            raise errors.ConceptNetworkError(f'root {root!r} must be a selector')
        self.root = root
        self._check_children()
        self._check_acyclic()
        self._check_reachable()
        for node in self.nodes.values():
            _check_specs(node)

    def __getitem__(self, name: str):
        if name not in self.nodes:
            raise errors.UnknownConceptError(f'no concept {name!r} in the network; it has {sorted(self.nodes)}')
        return self.nodes[name]

    @property
    def selectors(self):
        return [n for n in self.nodes.values() if n.is_selector]

    def paths(self):
        """Every root-to-node path, as tuples of names (a shared node appears once per path)."""
        out = []

        def visit(name, prefix):
            path = prefix + (name,)
            out.append(path)
            for child in self.nodes[name].children:
                visit(child, path)
        visit(self.root, ())
        return out

    def _check_children(self):
        for node in self.nodes.values():
            missing = [c for c in node.children if c not in self.nodes]
            if missing:
                raise errors.MissingChildError(f'selector {node.name!r} has children {missing} that are not '
                                               f'in the network')
            if node.is_selector and not node.children:
                raise errors.ConceptNetworkError(f'selector {node.name!r} has no children')
            if node.is_selector and len(set(node.children)) != len(node.children):
                raise errors.DuplicateNameError(f'selector {node.name!r} lists a child twice: {node.children}')

    def _check_acyclic(self):
        state = {}  # name -> 'visiting' or 'done'

        def visit(name, path):
            if state.get(name) == 'visiting':
                cycle = path[path.index(name):] + [name]
                raise errors.CycleError(f'concept network has a cycle: {" -> ".join(cycle)}')
            if state.get(name) == 'done':
                return
            state[name] = 'visiting'
            for child in self.nodes[name].children:
                visit(child, path + [name])
            state[name] = 'done'

        for name in self.nodes:
            visit(name, [])

    def _check_reachable(self):
        seen, stack = set(), [self.root]
        while stack:
            name = stack.pop()
            if name not in seen:
                seen.add(name)
                stack.extend(self.nodes[name].children)
        unreachable = sorted(set(self.nodes) - seen)
        if unreachable:
            raise errors.ConceptNetworkError(f'concepts {unreachable} cannot be reached from root '
                                             f'{self.root!r}')


def _fits(produced, expected, what: str, name: str):
    if expected is None or produced is None:
        return
    if not transforms.specs_compatible(produced, expected):
        raise errors.SpecMismatchError(
            f'concept {name!r}: {what} produces {transforms.describe(produced)} but '
            f'{transforms.describe(expected)} is expected')


def _check_specs(node):
    name = node.name
    if node.is_selector:
        policy = node.policy
        if policy is not None and policy.num_actions != node.num_children:
            raise errors.SpecMismatchError(
                f'selector {name!r} has {node.num_children} children but its policy has '
                f'{policy.num_actions} actions')
        _fits(node.state_transform.output_spec, getattr(policy, 'observation_spec', None),
              'its state transform', name)
        return
    _fits(transforms.WORLD_STATE_SPEC, node.state_transform.input_spec, 'the world state', name)
    _fits(node.state_transform.output_spec, getattr(node.policy, 'observation_spec', None),
          'its state transform', name)
    _fits(getattr(node.policy, 'action_spec', None), node.action_transform.input_spec, 'its policy', name)
    _fits(node.action_transform.output_spec, transforms.JOINT_VELOCITIES_SPEC, 'its action transform',
          name)
