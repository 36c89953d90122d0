"""The project's error types. The CLI maps them to one line on stderr and an exit code."""

from __future__ import annotations


class CobraError(Exception):
    """Base class: a failure the user should see as one clear line."""

    exit_code = 1


class InvalidInput(CobraError):
    """Bad input (map, plan file, config, option): exit code 2.

    The message should read ``FILE[:LINE]: field: what is wrong`` where a file is involved.
    """

    exit_code = 2


class PlanningFailed(CobraError):
    """The input was valid but no plan could be made (no path, NMPC failed): exit code 1."""

    exit_code = 1


class LimitViolation(CobraError):
    """A joint or servo limit would be exceeded (export without --clamp): exit code 1."""

    exit_code = 1


def check_duration(value: float, max_s: float, flag: str = "--duration") -> float:
    """``value`` if it is a number of seconds in (0, max_s], else InvalidInput naming ``flag``."""
    v = float(value)
    if not (0.0 < v <= max_s):  # NaN fails too
        raise InvalidInput(f"{flag}: must be > 0 and at most {max_s:g} s, got {value:g}")
    return v


def yaml_number_hint(value: object) -> str:
    """For a YAML string that reads as a number in exponent form (YAML 1.1, which yaml.safe_load
    follows, wants a decimal point and a signed exponent: ``1e-3`` and ``1.0e3`` are text, ``1.0e-3``
    and ``1.0e+3`` numbers): a hint how to write it as a number, else ""."""
    import re

    m = re.fullmatch(r"\s*([-+]?(?:\d+\.?\d*|\.\d+))[eE]([-+]?)(\d+)\s*", value) if isinstance(value, str) else None
    if m is None:
        return ""
    mant, sign, exp = m.groups()
    fix = f"{mant if '.' in mant else mant + '.0'}e{sign or '+'}{exp}"
    if fix == value.strip():  # already a YAML number: it was quoted
        return " (a quoted number: write it without quotes)"
    return f" (YAML reads {value.strip()} as text; write {fix})"
