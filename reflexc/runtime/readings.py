"""A controller's reading errors, which name the sensor, and the checks that word them.

The emitted _slow_quantize() calls these for the readings its fast path does not take.
"""


class ReadingError(ValueError):
    """A reading the controller cannot use; the message names the sensor."""


class SensorNameError(ReadingError, KeyError):
    """A sensor missing from the readings, or one the controller does not know."""

    __str__ = ValueError.__str__  # not KeyError's, which would quote the message


def _check(name, raw):
    # A reading is an int or a float: not a bool, not NaN.
    if isinstance(raw, bool) or not isinstance(raw, (int, float)) or raw != raw:
        raise ReadingError(f"sensor {name!r}: reading {raw!r} is not a number")


def _float(name, raw):
    _check(name, raw)
    try:
        return float(raw)
    except OverflowError:
        raise ReadingError(f"sensor {name!r}: reading {raw!r} is out of range") from None


def _outside(name, raw, domain):
    return ReadingError(f"sensor {name!r}: reading {raw!r} is not one of {list(domain)!r}")


def _bad_readings(readings, sensors, known):
    """The error for readings that lack one of `sensors`, hold a key not in `known` (the same
    names, as a frozenset), or are not a mapping."""
    if not hasattr(readings, "keys"):
        kind = type(readings).__name__
        return ReadingError(f"readings must be a mapping from sensor name to number, not {kind}")
    for name in sensors:
        if name not in readings:
            return SensorNameError(f"missing reading for sensor {name!r}")
    unknown = [key for key in readings if key not in known]
    if unknown:
        return SensorNameError(f"unknown sensor {min(unknown, key=str)!r}")
    return ReadingError("readings must be a mapping from sensor name to number")
