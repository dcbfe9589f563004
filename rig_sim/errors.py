"""Errors raised by rig_sim for bad input and numerical failure, and the YAML readers that turn every way a
YAML input can be bad (missing, not YAML, a tag, not UTF-8) into a one-line ``ParameterError``."""

from __future__ import annotations

import os
from typing import Any


class ParameterError(ValueError):
    """A parameter is out of its allowed range or otherwise invalid.

    The message always names the field, the offending value and what is allowed.
    """

    def __init__(self, field: str, value: object, allowed: str) -> None:
        self.field = field
        self.value = value
        self.allowed = allowed
        super().__init__(f"{field}={value!r} is invalid: allowed {allowed}")


def one_of(choices: object) -> str:
    """``"one of A, B, C"``: the allowed values of a choice as a user reads them (no Python list or quotes)."""
    return "one of " + ", ".join(str(c) for c in choices)  # type: ignore[union-attr]


class SimulationError(RuntimeError):
    """The integration blew up (non-finite or runaway state); nothing non-finite is written out."""


def _yaml_problem(exc: Exception) -> str:
    """What was allowed and what was found, one line (line/column 1-based, as editors count)."""
    import yaml

    mark = getattr(exc, "problem_mark", None)
    problem = getattr(exc, "problem", None) or str(exc)
    where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
    if isinstance(exc, yaml.constructor.ConstructorError):
        text = f"plain YAML without tags (!!python/..., !name); found{where}: {problem}"
    else:
        text = f"valid YAML; found a syntax error{where}: {problem}"
    return " ".join(text.split())


def parse_yaml(text: str, field: str) -> object:
    """``yaml.safe_load(text)``; a syntax error or a tag (``!!python/...``, ``!custom``) -> ``ParameterError``.

    ``field`` names the input in the message (e.g. ``--set amplitude``, ``parameters_yaml``).
    """
    import yaml

    try:
        return yaml.load(text, Loader=safe_loader())
    except yaml.YAMLError as exc:
        raise ParameterError(field, text, _yaml_problem(exc)) from None


def safe_loader() -> Any:
    """PyYAML's safe loader, libyaml's C one where PyYAML was built with it: the same documents, parsed ~6x faster
    (every run reads the vehicle and test files, every bag tool its metadata.yaml; measured on config/). The one
    choice of loader for every YAML rig_sim reads."""
    import yaml

    return getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def read_yaml_file(path: str | os.PathLike, what: str) -> object:
    """Parse the YAML file ``path``; every way that can fail becomes a one-line ``ParameterError``.

    ``what`` names the input (``test file``, ``vehicle file``). Missing file, folder, unreadable file, not
    UTF-8 text, YAML syntax error, YAML tag: each message names the file and, for YAML, line and column.
    Returns what ``yaml.safe_load`` returns (None for an empty file: the caller decides whether that is allowed).
    """
    import yaml

    p = str(path)
    try:
        with open(path, encoding="utf-8") as fh:
            return yaml.load(fh, Loader=safe_loader())
    except FileNotFoundError:
        raise ParameterError(what, p, "an existing YAML file") from None
    except IsADirectoryError:
        raise ParameterError(what, p, "a YAML file, not a folder") from None
    except UnicodeDecodeError as exc:
        raise ParameterError(what, p, f"UTF-8 YAML text (byte {exc.start} is not UTF-8)") from None
    except OSError as exc:
        raise ParameterError(what, p, f"a readable YAML file ({exc.strerror})") from None
    except yaml.YAMLError as exc:
        raise ParameterError(what, p, _yaml_problem(exc)) from None
