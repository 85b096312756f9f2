"""Read rl-baselines3-zoo's Python-expression strings without evaluating them.

rl_zoo3 runs ``eval`` on some string hyper-parameters, e.g.::

    policy_kwargs: "dict(net_arch=[256, 256], activation_fn=nn.Tanh, log_std_init=-1.0)"
    normalize: "{'norm_obs': True, 'norm_reward': False}"

:func:`parse_zoo_expression` reads the subset such files use — ``dict(k=v, ...)``
calls, ``{...}`` / ``[...]`` / ``(...)`` displays, numbers (with a sign),
strings, ``True`` / ``False`` / ``None``, and the activation classes
``nn.<Name>`` (also ``th.nn.<Name>``, ``torch.nn.<Name>``) of
:data:`ACTIVATION_CLASSES` — from the syntax tree (``ast.parse``), and refuses
anything else (names, other calls, attributes, operators, comprehensions,
lambdas) with a ``ValueError`` naming the field and what it found.  Nothing is
imported and nothing is run.  Activation classes come back as the project's
names (``nn.Tanh`` → ``"tanh"``); :func:`zoo_activation` writes them back.
"""

from __future__ import annotations

import ast
from typing import Any

# rl_zoo3's own files name activations through these module aliases (``import torch as th; from torch import nn``).
TORCH_NN_PREFIXES = ("nn", "th.nn", "torch.nn")
ACTIVATION_CLASSES = {"Tanh": "tanh", "ReLU": "relu", "ELU": "elu"}  # the classes agents.train maps back
MAX_EXPRESSION_CHARS = 4096  # a policy_kwargs string is ~100 characters; this bounds the parse
MAX_DEPTH = 8  # dict(net_arch=dict(pi=[64])) nests 3 deep; deeper input is refused, not recursed into


class _Activation(str):
    """An activation class's project name, marked as having been written ``nn.<Name>`` (not a plain string)."""


def _dotted(node: ast.AST) -> str | None:
    parts: list[str] = []
    while isinstance(node, ast.Attribute):
        parts.append(node.attr)
        node = node.value
    if not isinstance(node, ast.Name):
        return None
    parts.append(node.id)
    return ".".join(reversed(parts))


def _refuse(where: str, node: ast.AST, why: str) -> ValueError:
    text = ast.unparse(node)
    shown = text if len(text) <= 60 else text[:60] + "…"
    return ValueError(f"{where}: {why}, got {shown!r} (rl_zoo3 would eval it; spacecapture reads literals only)")


def _value(node: ast.AST, where: str, depth: int) -> Any:
    if depth > MAX_DEPTH:
        raise _refuse(where, node, f"nested more than {MAX_DEPTH} levels deep")
    if isinstance(node, ast.Constant) and isinstance(node.value, (bool, int, float, str, type(None))):
        return node.value
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        inner = node.operand
        if isinstance(inner, ast.Constant) and type(inner.value) in (int, float):
            return -inner.value if isinstance(node.op, ast.USub) else inner.value
        raise _refuse(where, node, "a sign may only precede a number")
    if isinstance(node, (ast.List, ast.Tuple)):
        return [_value(item, f"{where}[{i}]", depth + 1) for i, item in enumerate(node.elts)]
    if isinstance(node, ast.Dict):
        out: dict[str, Any] = {}
        for key, item in zip(node.keys, node.values, strict=True):
            if not (isinstance(key, ast.Constant) and isinstance(key.value, str)):
                raise _refuse(where, key if key is not None else node, "dict keys must be quoted strings")
            out[key.value] = _value(item, f"{where}.{key.value}", depth + 1)
        return out
    if isinstance(node, ast.Call):
        if _dotted(node.func) != "dict" or node.args or any(k.arg is None for k in node.keywords):
            raise _refuse(where, node, "the only call allowed is dict(key=value, ...)")
        return {k.arg: _value(k.value, f"{where}.{k.arg}", depth + 1) for k in node.keywords}
    name = _dotted(node)
    if name is not None:
        prefix, _, leaf = name.rpartition(".")
        if prefix in TORCH_NN_PREFIXES and leaf in ACTIVATION_CLASSES:
            return _Activation(ACTIVATION_CLASSES[leaf])
        allowed = [f"nn.{c}" for c in ACTIVATION_CLASSES]
        raise _refuse(where, node, f"the only names allowed are the activation classes {allowed}")
    raise _refuse(where, node, "not a literal (numbers, strings, True/False/None, lists, dicts, dict(...))")


def _check_activations(value: Any, where: str) -> None:
    """``activation_fn`` must be written as a class (``nn.Tanh``): rl_zoo3 would pass a string on to SB3."""
    if isinstance(value, dict):
        for key, item in value.items():
            if key == "activation_fn" and not isinstance(item, _Activation):
                raise ValueError(
                    f"{where}.activation_fn must be one of {[f'nn.{c}' for c in ACTIVATION_CLASSES]} "
                    f"(a class, as rl_zoo3 writes it), got {item!r}"
                )
            _check_activations(item, f"{where}.{key}")
    elif isinstance(value, list):
        for i, item in enumerate(value):
            _check_activations(item, f"{where}[{i}]")


def _plain(value: Any) -> Any:
    if isinstance(value, _Activation):
        return str(value)
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_plain(v) for v in value]
    return value


def parse_zoo_expression(text: Any, where: str) -> Any:
    """The value of rl_zoo3's expression string ``text`` (see the module docstring); ``ValueError`` otherwise.

    ``where`` names the field in error messages (e.g. ``"ppo.yml [default]: policy_kwargs"``).
    """
    if not isinstance(text, str):
        raise TypeError(f"{where}: expected a string expression, got {type(text).__name__}")
    if len(text) > MAX_EXPRESSION_CHARS:
        raise ValueError(f"{where}: expression of {len(text)} characters, more than the {MAX_EXPRESSION_CHARS} allowed")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        raise ValueError(f"{where}: not a Python literal expression ({exc.msg} at column {exc.offset})") from None
    except (RecursionError, MemoryError):  # the parser's own nesting limit, before MAX_DEPTH is reached
        raise ValueError(f"{where}: expression nested too deeply") from None
    value = _value(tree.body, where, 0)
    _check_activations(value, where)
    return _plain(value)


def zoo_activation(name: str) -> str:
    """``"tanh"`` → ``"nn.Tanh"``: the project's activation name as rl_zoo3 writes it."""
    for cls, project in ACTIVATION_CLASSES.items():
        if project == name:
            return f"nn.{cls}"
    raise ValueError(f"activation_fn must be one of {sorted(ACTIVATION_CLASSES.values())}, got {name!r}")


__all__ = ["ACTIVATION_CLASSES", "MAX_EXPRESSION_CHARS", "parse_zoo_expression", "zoo_activation"]
