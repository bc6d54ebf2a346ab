"""Progress bars that redraw in place in a terminal, and write a line every few seconds into a log.

tqdm redraws with carriage returns, which a log file or a CI console keeps as one ever-growing line;
away from a terminal these bars write whole lines instead, at most one every `LOG_INTERVAL_SECONDS`.
"""

import sys

import tqdm

LOG_INTERVAL_SECONDS = 10.0


class _LogLines(tqdm.tqdm):
    """A tqdm bar whose every refresh is one line of text."""

    def display(self, msg=None, pos=None):
        del pos  # Unused: one bar at a time, each refresh on its own line.
        self.fp.write((self.__str__() if msg is None else msg) + '\n')
        self.fp.flush()
        return True


def bar(iterable=None, file=None, **kwargs) -> tqdm.tqdm:
    """`tqdm.tqdm(iterable, **kwargs)`, as lines every `LOG_INTERVAL_SECONDS` where `file` (stderr by
    default) is not a terminal."""
    file = file if file is not None else sys.stderr
    if file.isatty():
        return tqdm.tqdm(iterable, file=file, **kwargs)
    kwargs.setdefault('mininterval', LOG_INTERVAL_SECONDS)
    return _LogLines(iterable, file=file, ascii=True, **kwargs)
