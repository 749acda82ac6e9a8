"""One line for a YAML syntax error, wherever Tandem reads a YAML file."""

from __future__ import annotations

import yaml

__all__ = ["yaml_error_line", "yaml_problem"]


def yaml_problem(error: yaml.YAMLError) -> tuple[int | None, str]:
    """(line from 1, or None; what is wrong, on one line) of a YAML syntax error."""
    if not isinstance(error, yaml.MarkedYAMLError) or error.problem is None:
        return None, " ".join(str(error).split())
    mark = error.problem_mark
    line = None if mark is None else mark.line + 1
    where = "" if mark is None else f"column {mark.column + 1}: "
    context = f" ({error.context})" if error.context else ""
    return line, f"{where}{error.problem}{context}"


def yaml_error_line(source: str, error: yaml.YAMLError) -> str:
    """``source:line: not valid YAML: what is wrong``, on one line."""
    line, problem = yaml_problem(error)
    place = source if line is None else f"{source}:{line}"
    return f"{place}: not valid YAML: {problem}"
