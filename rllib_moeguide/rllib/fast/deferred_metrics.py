"""Metrics for an RLlib ``MetricsLogger`` kept aside and logged in one go, reducing to what logging them one by
one gives.

The fast path reduces a local EnvRunner's and a local Learner's metrics once per training
iteration, but RLlib's code logs a dozen values per env step and per update
(``MetricsLogger.log_value``: key lookups, a lock, a Stats push each). Kept here instead:
counters (``reduce="sum"`` / ``"lifetime_sum"``) as one running sum, ``window=1`` values as
the last one, everything else (EMAs, windows, means) as the list of values, pushed in order
at the flush -- so the reduced results are those of logging each value as it came.
:class:`MetricsRecorder` stands in for a ``MetricsLogger`` while RLlib's own logging code
runs (the keys and options stay RLlib's).
"""

from __future__ import annotations

__all__ = ["DeferredMetrics", "MetricsRecorder"]

Key = str | tuple[str, ...]


class DeferredMetrics:
    """Values for a ``MetricsLogger``, kept here and logged in one go (:meth:`flush_into`), in arrival order per key.

    ``add`` is for counters (``reduce="sum"`` or ``"lifetime_sum"``: one summed value is
    what many would reduce to), ``last`` for ``window=1`` values (only the last counts),
    ``push`` for everything else (each value is pushed, so EMAs and windows come out as
    if logged one by one).
    """

    def __init__(self) -> None:
        self._sums: dict[Key, list] = {}
        self._lasts: dict[Key, list] = {}
        self._pushes: dict[Key, list] = {}

    def add(self, key: Key, value, **kwargs) -> None:
        entry = self._sums.get(key)
        if entry is None:
            self._sums[key] = [value, kwargs]
        else:
            entry[0] += value

    def last(self, key: Key, value, **kwargs) -> None:
        self._lasts[key] = [value, kwargs]

    def push(self, key: Key, value, **kwargs) -> None:
        entry = self._pushes.get(key)
        if entry is None:
            self._pushes[key] = [[value], kwargs]
        else:
            entry[0].append(value)

    def __bool__(self) -> bool:
        return bool(self._sums or self._lasts or self._pushes)

    def flush_into(self, metrics) -> None:
        """Log everything kept into ``metrics`` (RLlib's ``MetricsLogger``) and forget it."""
        for key, (value, kwargs) in self._sums.items():
            metrics.log_value(key, value, **kwargs)
        for key, (value, kwargs) in self._lasts.items():
            metrics.log_value(key, value, **kwargs)
        for key, (values, kwargs) in self._pushes.items():
            metrics.log_value(key, values[0], **kwargs)  # creates the Stats object as RLlib would
            if len(values) > 1:
                stats = metrics._get_key(key)  # the same push log_value makes, without the key lookups per value
                for value in values[1:]:
                    stats.push(value)
        self._sums.clear()
        self._lasts.clear()
        self._pushes.clear()


class MetricsRecorder:
    """A ``MetricsLogger`` stand-in whose ``log_value`` goes to a :class:`DeferredMetrics` (see the module
    docstring)."""

    def __init__(self, deferred: DeferredMetrics) -> None:
        self.deferred = deferred

    def log_value(self, key: Key, value, *, reduce=None, window=None, **kwargs) -> None:
        options = {
            name: option for name, option in dict(reduce=reduce, window=window, **kwargs).items() if option is not None
        }
        if reduce in ("sum", "lifetime_sum") and window is None:
            self.deferred.add(key, value, **options)
        elif window == 1 and reduce in (None, "mean"):
            self.deferred.last(key, value, **options)
        else:
            self.deferred.push(key, value, **options)
