"""Reading YAML input safely, and the one message format for bad input.

Every YAML file and ``--set`` value the project reads goes through
:func:`read_yaml` / :func:`parse_yaml_value`:

- files are capped at :data:`MAX_YAML_BYTES` and must be UTF-8 text;
- aliases (``*name``) are refused, so an alias bomb cannot expand;
- duplicate keys are refused instead of the last one winning silently;
- ``1e-3`` is a number (YAML 1.2), not the string YAML 1.1 makes of it.

Validation errors of pydantic models are turned into one line that names the
source, the field, the offending value (truncated) and what is allowed.
This module imports neither JAX nor MuJoCo.
"""

from __future__ import annotations

import re
import typing
from pathlib import Path
from typing import Annotated

import pydantic
import yaml

from quad_jax.core.errors import ConfigError

MAX_YAML_BYTES = 1 << 20  # 1 MiB: configs, specs and gaits are a few kB
MAX_ECHO_CHARS = 80  # longest piece of user input repeated in a message


def shorten(text: str, limit: int = MAX_ECHO_CHARS) -> str:
    """``text`` cut to ``limit`` characters, with the cut marked."""
    text = str(text)
    return text if len(text) <= limit else text[: limit - 15] + f"... ({len(text)} chars)"


class _StrictLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` without aliases or duplicate keys, with YAML 1.2 exponents."""

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            mark = self.peek_event().start_mark
            raise yaml.composer.ComposerError(
                None, None, "YAML aliases (*name) are not allowed", mark)
        return super().compose_node(parent, index)

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            try:
                duplicate = key in seen
                seen.add(key)
            except TypeError:  # an unhashable key: the base class reports it
                continue
            if duplicate:
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key {shorten(repr(key))}", key_node.start_mark)
        return super().construct_mapping(node, deep)


_StrictLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?[0-9][0-9_]*(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"))


def _load(text: str, source: str):
    try:
        return yaml.load(text, Loader=_StrictLoader)  # noqa: S506 (a SafeLoader subclass)
    except yaml.YAMLError as err:
        raise ConfigError(f"{source} is not valid YAML: {shorten(' '.join(str(err).split()), 300)}"
                          ) from None
    except RecursionError:
        raise ConfigError(f"{source} is nested too deeply to be a config") from None


def read_yaml(path, what: str = "config file") -> dict:
    """Read a YAML mapping from ``path`` (an empty file is ``{}``).

    Raises:
      ConfigError: the path is missing or not a file, larger than
        :data:`MAX_YAML_BYTES`, not UTF-8, not valid YAML (aliases and duplicate
        keys included), or not a mapping.
    """
    path = Path(path)
    source = f"{what} {shorten(repr(str(path)), 200)}"
    try:
        if not path.is_file():
            raise ConfigError(f"{source} does not exist or is not a file")
        size = path.stat().st_size
        if size > MAX_YAML_BYTES:
            raise ConfigError(f"{source} is {size} bytes; at most {MAX_YAML_BYTES} are allowed")
        raw = path.read_bytes()
    except OSError as err:
        raise ConfigError(f"{source} cannot be read: {err.strerror or err}") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        raise ConfigError(f"{source} is not UTF-8 text (byte {err.start}: "
                          f"{raw[err.start:err.start + 1]!r})") from None
    data = _load(text, source)
    if data is not None and not isinstance(data, dict):
        raise ConfigError(f"{source} must hold a mapping (key: value lines), "
                          f"got {type(data).__name__}")
    return data or {}


def parse_yaml_value(raw: str, source: str):
    """One YAML value from the command line (``--set key=VALUE``), read as files are."""
    if len(raw) > MAX_YAML_BYTES:
        raise ConfigError(f"{source}: value of {len(raw)} characters is too long")
    return _load(raw, source)


class StrictModel(pydantic.BaseModel):
    """Base of every config schema: unknown keys, coercions, NaN and infinity refused."""

    model_config = pydantic.ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)


Range = Annotated[list[float], pydantic.BeforeValidator(
    lambda v: list(v) if isinstance(v, tuple) else v)]  # [low, high]; tuples accepted


def check_range(name: str, v, low: float | None = None, high: float | None = None,
                open_low: bool = False):
    """``v`` is ``[lo, hi]`` with ``lo <= hi`` inside ``[low, high]`` (``(low, high]``
    with ``open_low``); None passes. Raises ``ValueError`` naming ``name``."""
    if v is None:
        return v
    if len(v) != 2 or v[0] > v[1]:
        raise ValueError(f"{name} must be [low, high] with low <= high, got {v}")
    below = low is not None and (v[0] <= low if open_low else v[0] < low)
    if below or (high is not None and v[1] > high):
        lo_txt = "-inf" if low is None else f"{low:g}"
        hi_txt = "inf" if high is None else f"{high:g}"
        raise ValueError(f"{name} = {v} must lie in {'(' if open_low else '['}{lo_txt}, "
                         f"{hi_txt}]")
    return v


def _inner_model(annotation) -> type[pydantic.BaseModel] | None:
    """The model class inside an annotation (``M``, ``M | None``, ``list[M]``), if any."""
    if isinstance(annotation, type) and issubclass(annotation, pydantic.BaseModel):
        return annotation
    for arg in typing.get_args(annotation):
        found = _inner_model(arg)
        if found is not None:
            return found
    return None


def _resolve_loc(model, loc: tuple, extra: bool):
    """A pydantic error location as a dotted field path, and the model holding its last
    field. Union-branch tags (such as 'float' or 'list[float]') are dropped; ``extra``:
    the last element is an unknown key."""
    cur = parent = model
    parts: list[str] = []
    for el in loc:
        if isinstance(el, int):
            parts.append(f"[{el}]")
        elif cur is not None and el in cur.model_fields:
            parts.append(("." if parts else "") + el)
            parent, cur = cur, _inner_model(cur.model_fields[el].annotation)
        elif extra and el == loc[-1]:
            parts.append(("." if parts else "") + str(el))
            parent, cur = cur, None
        else:
            cur = None  # a union branch tag
    return "".join(parts), parent


def _describe(e: dict, parent) -> str:
    allowed = f"; allowed keys here: {', '.join(parent.model_fields)}" if parent else ""
    if e["type"] == "extra_forbidden":
        return (f"unknown key {shorten(repr(e['loc'][-1]))} (not allowed{allowed}) "
                f"(got {shorten(repr(e.get('input')))})")
    if e["type"] == "missing":
        return f"required field is missing{allowed}"
    return f"{e['msg'].removeprefix('Value error, ')} (got {shorten(repr(e.get('input')))})"


def format_validation_error(err: pydantic.ValidationError, source: str, model=None,
                            what: str = "config") -> str:
    """One line naming each invalid field of ``model``, its value and the rule it breaks."""
    grouped: dict[str, list[str]] = {}
    for e in err.errors():
        field, parent = _resolve_loc(model, tuple(e["loc"]), e["type"] == "extra_forbidden")
        msg = _describe(e, parent) if field else e["msg"].removeprefix("Value error, ")
        if msg not in grouped.setdefault(field, []):
            grouped[field].append(msg)
    parts = [f"field '{f}': {' or '.join(m)}" if f else " or ".join(m)
             for f, m in grouped.items()]
    return f"invalid {what} {source}: " + "; ".join(parts)


def validate(model: type[pydantic.BaseModel], data, source: str = "<dict>",
             what: str = "config", error: type[ValueError] = ConfigError):
    """Validate ``data`` against a pydantic model, raising ``error`` (one line)."""
    try:
        return model.model_validate(data if data is not None else {})
    except pydantic.ValidationError as err:
        raise error(format_validation_error(err, source, model, what)) from None
