"""Frozen config dataclasses: each field checked when the config is built, and overrides by name.

Every config (the tasks', the concepts', TRPO's, DQN's, the trainings') declares the range of each of
its numeric fields in `FIELD_BOUNDS` and calls `check_fields(self)` in `__post_init__`. The field's
annotation gives its type; `check_fields` then refuses a value of the wrong type, a NaN or infinite
number, or one outside its range, with the field's name and the value, when the config is built
rather than where the value is first used (a NaN distance pays NaN every step; a negative lift
height pays the bonus at the first step). Values of the right kind are normalised: ints to float for
float fields, lists (as JSON stores tuples) to tuples.

Tasks, TRPO and DQN configs also change by name from the command line (`--set`, `--trpo`, `--dqn`); a
mistyped name must fail there, not be ignored (`with_overrides`).
"""

import collections.abc
import dataclasses
import functools
import math
import numbers
import typing
from typing import Any, Mapping, NamedTuple, Optional, Tuple

import numpy as np

from tasks.shared import constants


class Bound(NamedTuple):
    """The values a numeric field (or each element of a tuple field) may take, or a field's choices."""
    low: float = -math.inf
    high: float = math.inf
    low_open: bool = False  # True: the value must exceed `low`; False: it may equal it.
    high_open: bool = False
    choices: Optional[Tuple[Any, ...]] = None  # For a str field: the only values it may take.

    def admits(self, value) -> bool:
        if self.choices is not None:
            return value in self.choices
        above = value > self.low if self.low_open else value >= self.low
        below = value < self.high if self.high_open else value <= self.high
        return above and below

    def describe(self) -> str:
        if self.choices is not None:
            return 'one of ' + ', '.join(repr(c) for c in self.choices)
        if self.high == math.inf and self.low == 0 and self.low_open:
            return 'positive'
        if self.high == math.inf:
            return ('> ' if self.low_open else '>= ') + f'{self.low:g}'
        if self.low == -math.inf:
            return ('< ' if self.high_open else '<= ') + f'{self.high:g}'
        return ('in ' + ('(' if self.low_open else '[') + f'{self.low:g}, {self.high:g}'
                + (')' if self.high_open else ']'))


POSITIVE = Bound(0.0, low_open=True)
NON_NEGATIVE = Bound(0.0)
UNIT_INTERVAL = Bound(0.0, 1.0)
ANY_FINITE = Bound()
COUNT = Bound(1)  # A positive int: a budget, a size, a number of episodes.
DEGREES = Bound(0.0, 180.0, low_open=True)  # An angle limit or tolerance in degrees.
# A finger velocity command the actuators can take, rad/s.
FINGER_COMMAND = Bound(-constants.FINGER_VELOCITY_LIMIT, constants.FINGER_VELOCITY_LIMIT)


def at_least(low: float) -> Bound:
    return Bound(low)


def between(low: float, high: float) -> Bound:
    return Bound(low, high)


def one_of(*choices) -> Bound:
    return Bound(choices=tuple(choices))


def check_fields(config) -> None:
    """Checks and normalises every field of dataclass `config` against its annotation and bound.

    Raises:
      ValueError: naming the first field whose value has the wrong type, is not finite or is out of
        its bound, and the value.
      TypeError: when the config class declares a bound for a field it does not have, or lacks one
        for a numeric field (a mistake in the class, not in the value).
    """
    config_class = type(config)
    hints = _type_hints(config_class)
    bounds = getattr(config_class, 'FIELD_BOUNDS', {})
    fields = dataclasses.fields(config)
    unknown = sorted(set(bounds) - {f.name for f in fields})
    if unknown:
        raise TypeError(f'{config_class.__name__}.FIELD_BOUNDS names fields it lacks: {unknown}')
    for field in fields:
        value = getattr(config, field.name)
        checked = _checked(field.name, value, hints[field.name], bounds.get(field.name), config_class)
        if checked is not value:
            object.__setattr__(config, field.name, checked)


@functools.lru_cache(maxsize=None)
def _type_hints(config_class) -> dict:
    """The class's resolved annotations, once per class (configs are built at every task load)."""
    return typing.get_type_hints(config_class)


def numeric_fields_without_bounds(config_class) -> list:
    """The fields of `config_class` holding numbers (or str choices) that declare no bound."""
    hints = _type_hints(config_class)
    bounds = getattr(config_class, 'FIELD_BOUNDS', {})
    return [f.name for f in dataclasses.fields(config_class)
            if f.name not in bounds and _holds_numbers(hints[f.name])]


def _holds_numbers(annotation) -> bool:
    if annotation in (int, float):
        return True
    return any(_holds_numbers(a) for a in typing.get_args(annotation) if a is not Ellipsis)


def _checked(name, value, annotation, bound, config_class):
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if origin is typing.Union:
        options = [a for a in args if a is not type(None)]
        if value is None and len(options) < len(args):
            return None
        if len(options) == 1:
            try:
                return _checked(name, value, options[0], bound, config_class)
            except ValueError as e:  # Say that None (the option off) is allowed too.
                raise ValueError(str(e).replace(', got ', ' or None, got ', 1)) from None
        for option in options:
            try:
                return _checked(name, value, option, bound, config_class)
            except ValueError:
                pass
        kinds = ' or '.join(_kind(a) for a in args)
        raise ValueError(f'`{name}` must be {kinds}, got {value!r}')
    if annotation is tuple or origin is tuple:
        return _checked_tuple(name, value, args, bound, config_class)
    if origin is not None and isinstance(origin, type) and issubclass(origin, collections.abc.Mapping):
        if not isinstance(value, collections.abc.Mapping):
            raise ValueError(f'`{name}` must be a mapping, got {value!r}')
        return value
    if annotation is bool:
        if not isinstance(value, (bool, np.bool_)):
            raise ValueError(f'`{name}` must be True or False, got {value!r}')
        return bool(value) if not isinstance(value, bool) else value
    if annotation is int:
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
            raise ValueError(f'`{name}` must be an integer, got {value!r}')
        return _in_bound(name, value, int(value), bound, config_class)
    if annotation is float:
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
            raise ValueError(f'`{name}` must be a number, got {value!r}')
        if not math.isfinite(value):
            raise ValueError(f'`{name}` must be a finite number, got {value!r}')
        return _in_bound(name, value, float(value), bound, config_class)
    if annotation is str:
        if not isinstance(value, str):
            raise ValueError(f'`{name}` must be a string, got {value!r}')
        return _in_bound(name, value, value, bound, config_class) if bound is not None else value
    return value  # Any, or a class the config checks itself.


def _checked_tuple(name, value, args, bound, config_class):
    if not args:
        raise TypeError(f'{config_class.__name__}.{name} is a bare `tuple`: annotate its elements, '
                        'e.g. Tuple[float, ...]')
    if isinstance(value, (str, bytes)) or not isinstance(value, (tuple, list)):
        raise ValueError(f'`{name}` must be a tuple, got {value!r}')
    if args[-1] is not Ellipsis and len(args) != len(value):
        raise ValueError(f'`{name}` must hold {len(args)} values, got {value!r}')
    element_types = [args[0]] * len(value) if args[-1] is Ellipsis else list(args)
    checked = tuple(_checked(f'{name}[{i}]', v, t, bound, config_class)
                    for i, (v, t) in enumerate(zip(value, element_types)))
    return value if isinstance(value, tuple) and all(a is b for a, b in zip(checked, value)) else checked


def _in_bound(name, given, value, bound, config_class):
    """`value` (`given` converted to its field's type) if `bound` admits it; `given` if unchanged."""
    if bound is None:
        raise TypeError(f'{config_class.__name__}.FIELD_BOUNDS declares no bound for `{name}`')
    if not bound.admits(value):
        raise ValueError(f'`{name}` must be {bound.describe()}, got {given!r}')
    return given if type(given) is type(value) else value


def _kind(annotation) -> str:
    if annotation is type(None):
        return 'None'
    if typing.get_origin(annotation) is tuple or annotation is tuple:
        return 'a tuple'
    return {int: 'an integer', float: 'a number', str: 'a string', bool: 'True or False'}.get(
        annotation, getattr(annotation, '__name__', str(annotation)))


SEED_LIMIT = 2 ** 32  # Seeds are what np.random.RandomState takes: integers in [0, 2**32).


def check_seed(seed, name: str = 'seed') -> int:
    """`seed` as an int, if it is an integer in [0, 2**32) (not a bool); otherwise a ValueError."""
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, numbers.Integral):
        raise ValueError(f'`{name}` must be an integer in [0, 2**32), got {seed!r}')
    if not 0 <= seed < SEED_LIMIT:
        raise ValueError(f'`{name}` must be in [0, 2**32), got {seed!r}')
    return int(seed)


def check_count(value, name: str) -> int:
    """`value` as an int, if it is a positive integer (episodes, steps; not a bool); else a ValueError."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral) or value <= 0:
        raise ValueError(f'`{name}` must be a positive integer, got {value!r}')
    return int(value)


def with_overrides(config_class, overrides: Mapping[str, Any]):
    """`config_class(**overrides)`, rejecting unknown fields with the list of valid ones."""
    fields = {f.name for f in dataclasses.fields(config_class)}
    unknown = sorted(set(overrides) - fields)
    if unknown:
        raise ValueError(f'unknown {config_class.__name__} fields {unknown}; valid fields are '
                         f'{sorted(fields)}')
    return config_class(**overrides)
