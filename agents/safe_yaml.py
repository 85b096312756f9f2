"""Bounded YAML reading for hyper-parameter files, ``--set`` values and run configurations.

``yaml.safe_load`` builds no objects, but it still expands aliases: a few
hundred bytes of nested ``&a``/``*a`` references (a "billion laughs" file)
expand to gigabytes.  The files this project reads never need aliases (its own
writer emits none), so :func:`load_yaml` refuses any, and refuses files over
:data:`MAX_YAML_BYTES` before parsing.  Errors never echo the parsed value.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

MAX_YAML_BYTES = 256 * 1024  # a hyper-parameter file or config.yml is a few kB; this leaves room for comments


def _loader_class() -> type:
    import yaml

    class NoAliasSafeLoader(yaml.SafeLoader):
        """``yaml.SafeLoader`` that stops at the first alias instead of expanding it."""

        def compose_node(self, parent: Any, index: Any) -> Any:
            if self.check_event(yaml.events.AliasEvent):
                mark = self.peek_event().start_mark
                raise yaml.composer.ComposerError(None, None, "aliases (*name) are not allowed in this file", mark)
            return super().compose_node(parent, index)

    return NoAliasSafeLoader


def load_yaml(text: str, where: str, max_bytes: int = MAX_YAML_BYTES) -> Any:
    """``text`` parsed as YAML without aliases; ``ValueError`` naming ``where`` if too large, aliased or invalid."""
    import yaml

    if not isinstance(text, str):
        raise TypeError(f"{where}: YAML text must be a str, got {type(text).__name__}")
    size = len(text.encode("utf-8"))
    if size > max_bytes:
        raise ValueError(f"{where} is {size} bytes, more than the {max_bytes} allowed for YAML input")
    try:
        return yaml.load(text, Loader=_loader_class())
    except yaml.YAMLError as exc:
        # The problem and its position only: the message never includes an expanded value.
        problem = getattr(exc, "problem", None) or type(exc).__name__
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        raise ValueError(f"{where} is not valid YAML ({problem}{at})") from None


def load_yaml_file(path: str | os.PathLike, where: str, max_bytes: int = MAX_YAML_BYTES) -> Any:
    """The YAML file ``path`` (at most ``max_bytes``) parsed by :func:`load_yaml`; ``ValueError`` if unreadable."""
    path = Path(path)
    try:
        size = path.stat().st_size
        if size > max_bytes:
            raise ValueError(f"{where} is {size} bytes, more than the {max_bytes} allowed for YAML input")
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ValueError(f"{where} cannot be read ({exc.strerror})") from None
    except UnicodeDecodeError as exc:
        raise ValueError(f"{where} is not UTF-8 text ({exc.reason})") from None
    return load_yaml(text, where, max_bytes)


__all__ = ["MAX_YAML_BYTES", "load_yaml", "load_yaml_file"]
