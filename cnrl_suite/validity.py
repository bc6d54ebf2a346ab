"""Validity regions: where a concept may start and keep running, in training and in deployment."""

import dataclasses
from typing import Optional, Tuple

from tasks.shared import concept as concept_module


def _changed(definition, changes: dict, what: str):
    """`definition` with some of its config's fields changed, the names checked."""
    if not changes:
        return definition
    fields = {f.name for f in dataclasses.fields(definition.config)}
    unknown = sorted(set(changes) - fields)
    if unknown:
        raise ValueError(f'{what} of {definition.name!r}: unknown config fields {unknown}')
    return type(definition)(dataclasses.replace(definition.config, **changes))


class ValidityRegion:
    """The states in which a concept may run, given by a concept definition's failure terminals.

    The region is the definition's: a state is outside it exactly when one of the definition's failure
    terminals holds, and a concept may start only inside it and short of its goal. A deployment region
    is the same definition with some of its config's limits changed (a margin, or a tighter space):
    `ValidityRegion(definition, cylinder_radius=0.015)`. `start_changes` narrows only where the concept
    may start, to the starts it was trained from, and leaves where it may keep running as trained:
    `ValidityRegion(stack_definition, start_changes={'d_max': 0.08})`.
    """

    def __init__(self, definition: concept_module.ConceptDefinition, start_changes: Optional[dict] = None,
                 **config_changes):
        self._definition = _changed(definition, config_changes, 'validity region')
        self._start = _changed(self._definition, dict(start_changes or {}), 'start region')
        self.changes = dict(config_changes)
        self.start_changes = dict(start_changes or {})

    def exit_reason(self, world, context) -> Optional[concept_module.Outcome]:
        """The failure terminal that puts `world` outside the region, or None inside it."""
        return self._definition.failure(world, context)

    def measure(self, outcome, world, context) -> Tuple[concept_module.Measurement, ...]:
        """The measured quantities behind exit reason `outcome`, against this region's limits."""
        return self._definition.measure(outcome, world, context)

    def start_refusal(self, world) -> Optional[str]:
        """Why the concept may not start in `world`, in words (None where it may)."""
        context = self._start.begin(world)
        failure = self._start.failure(world, context)
        if failure is not None:
            return concept_module.explain(failure, self._start.measure(failure, world, context))
        if self._start.succeeded(world, context):
            return 'already at its goal'
        return None if self._start.can_start(world) else 'outside the region where it may start'

    def contains(self, world, context) -> bool:
        return self.exit_reason(world, context) is None

    def can_start(self, world) -> bool:
        return self._start.can_start(world)

    def __repr__(self):
        start = f', start_changes={self.start_changes}' if self.start_changes else ''
        return f'ValidityRegion({self._definition.name!r}, {self.changes}{start})'
