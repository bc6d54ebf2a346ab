"""Validity regions: where a concept may start and keep running, in training and in deployment."""

import dataclasses
from typing import Optional

from tasks.shared import concept as concept_module


class ValidityRegion:
    """The states in which a concept may run, given by a concept definition's failure terminals.

    The region is the definition's: a state is outside it exactly when one of the definition's failure
    terminals holds, and a concept may start only inside it and short of its goal. A deployment region
    is the same definition with some of its config's limits changed (a margin, or a tighter space):
    `ValidityRegion(definition, cylinder_radius=0.015)`.
    """

    def __init__(self, definition: concept_module.ConceptDefinition, **config_changes):
        if config_changes:
            fields = {f.name for f in dataclasses.fields(definition.config)}
            unknown = sorted(set(config_changes) - fields)
            if unknown:
                raise ValueError(f'validity region of {definition.name!r}: unknown config fields {unknown}')
            definition = type(definition)(dataclasses.replace(definition.config, **config_changes))
        self._definition = definition
        self.changes = dict(config_changes)

    def exit_reason(self, world, context) -> Optional[concept_module.Outcome]:
        """The failure terminal that puts `world` outside the region, or None inside it."""
        return self._definition.failure(world, context)

    def contains(self, world, context) -> bool:
        return self.exit_reason(world, context) is None

    def can_start(self, world) -> bool:
        return self._definition.can_start(world)

    def __repr__(self):
        return f'ValidityRegion({self._definition.name!r}, {self.changes})'
