"""Frozen config dataclasses built from overrides, naming any field a config does not have.

Tasks, TRPO and DQN configs all change by name from the command line (`--set`, `--trpo`, `--dqn`); a
mistyped name must fail there, not be ignored.
"""

import dataclasses


def with_overrides(config_class, overrides: dict):
    """`config_class(**overrides)`, rejecting unknown fields with the list of valid ones."""
    fields = {f.name for f in dataclasses.fields(config_class)}
    unknown = sorted(set(overrides) - fields)
    if unknown:
        raise ValueError(f'unknown {config_class.__name__} fields {unknown}; valid fields are '
                         f'{sorted(fields)}')
    return config_class(**overrides)
