"""Class → action mappings from the command line, from files and by name (the shipped ``coco-kitchen``).

Three spellings, each giving an :class:`~parc.perception.mapping.ActionMapping` that remembers where every
explicit entry came from (``file:line`` or ``--map``), so that a symbol that is not a terminal of the plan
library is reported there:

- ``CLASS=ACTION`` items (``parc run --map cup=Hold(cup)``): :func:`parse_map_item`;
- a mapping file (``--map-file FILE``, ``mapping: {from: FILE}`` in a pipeline configuration):
  ``.yaml`` / ``.yml`` files hold either the configuration form (``hands``, ``actions``, ``default``,
  ``ignore``) or a flat ``class: action`` mapping; any other file holds ``class = action`` lines (``#``
  comments, blank lines ignored). A file lists *the* mapping: classes it does not name make no action;
- a shipped mapping by name (``--map-file coco-kitchen``, ``mapping: coco-kitchen``): :data:`NAMED_MAPPINGS`.

``coco-kitchen`` maps each COCO class a hand can hold in a kitchen to ``Hold(<COCO class name>)`` (exactly
COCO's spelling, ``Hold(wine glass)``), with ``hand`` as the hand class (the ``mediapipe`` hand detector's);
every other COCO class (``person``, ``dining table``, ``oven``, …) makes no action. It is an allow-list
(``only``), not explicit entries: a library without ``Hold(broccoli)`` simply never observes broccoli.

>>> m = named_mapping("coco-kitchen")
>>> m.action_for("wine glass"), m.action_for("person"), m.hands
('Hold(wine glass)', None, ('hand',))
>>> parse_map_item("cup=Hold(mug)")
('cup', 'Hold(mug)')
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from parc.errors import ConfigError
from parc.perception.mapping import ActionMapping

__all__ = [
    "COCO_KITCHEN_CLASSES",
    "NAMED_MAPPINGS",
    "load_mapping_file",
    "mapping_config",
    "mapping_with_actions",
    "named_mapping",
    "parse_map_item",
    "resolve_mapping",
]

#: COCO classes a hand holds in a kitchen (utensils, tableware, food), in COCO's own spelling and order.
COCO_KITCHEN_CLASSES: tuple[str, ...] = (
    "bottle",
    "wine glass",
    "cup",
    "fork",
    "knife",
    "spoon",
    "bowl",
    "banana",
    "apple",
    "sandwich",
    "orange",
    "broccoli",
    "carrot",
    "hot dog",
    "pizza",
    "donut",
    "cake",
)

#: Shipped mappings by name.
NAMED_MAPPINGS: dict[str, ActionMapping] = {
    "coco-kitchen": ActionMapping(hands=("hand",), default="Hold({class})", only=COCO_KITCHEN_CLASSES),
}

_YAML_SUFFIXES = (".yaml", ".yml")
_FROM = "from"


def named_mapping(name: str) -> ActionMapping:
    """A shipped mapping by name (:data:`NAMED_MAPPINGS`)."""
    try:
        return NAMED_MAPPINGS[name]
    except KeyError:
        msg = f"mapping: unknown name {name!r}; expected a mapping file or one of {sorted(NAMED_MAPPINGS)}"
        raise ConfigError(msg) from None


def parse_map_item(text: str, *, where: str = "--map") -> tuple[str, str]:
    """``"CLASS=ACTION"`` → ``(class, action)`` (spaces around both trimmed: ``"wine glass = Hold(glass)"``)."""
    cls, sep, action = text.partition("=")
    cls, action = cls.strip(), action.strip()
    if not sep or not cls or not action:
        msg = f"{where}: expected CLASS=ACTION (e.g. cup=Hold(cup)), found {text!r}"
        raise ConfigError(msg)
    return cls, action


def mapping_with_actions(base: ActionMapping, actions: Mapping[str, str], *, origin: str) -> ActionMapping:
    """``base`` with ``actions`` added (overriding ``base``'s for the same classes), each remembered as ``origin``."""
    clash = sorted(set(actions) & set(base.hands))
    if clash:
        msg = f"{origin}: classes {clash} are hand classes of the mapping; expected object classes"
        raise ConfigError(msg)
    return ActionMapping(
        base.hands,
        {**base.actions, **actions},
        base.default,
        tuple(c for c in base.ignore if c not in actions),
        base.only,
        origins={**base.origins, **dict.fromkeys(actions, origin)},
    )


def load_mapping_file(name_or_path: str | Path, *, base_dir: Path | None = None) -> ActionMapping:
    """A mapping from a file, or a shipped mapping by name when no such file exists (see the module docstring).

    A relative path is looked up in ``base_dir`` first when given (a configuration file's folder).
    Errors name ``file:line`` and what was expected.
    """
    p = Path(name_or_path)
    if base_dir is not None and not p.is_absolute() and (base_dir / p).is_file():
        p = base_dir / p
    if not p.is_file():
        if str(name_or_path) in NAMED_MAPPINGS:
            return NAMED_MAPPINGS[str(name_or_path)]
        msg = (
            f"mapping: {str(name_or_path)!r} is neither a mapping file nor a shipped mapping; "
            f"expected a file (YAML or 'class = action' lines) or one of {sorted(NAMED_MAPPINGS)}"
        )
        raise ConfigError(msg)
    from parc.safeyaml import read_text

    text = read_text(p, error=ConfigError, what="the mapping file")  # size limit, UTF-8 with the byte offset
    if p.suffix.lower() in _YAML_SUFFIXES:
        return _from_yaml(text, str(p))
    return _from_lines(text, str(p))


def _from_lines(text: str, where: str) -> ActionMapping:
    actions: dict[str, str] = {}
    origins: dict[str, str] = {}
    for i, raw in enumerate(text.splitlines(), 1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        if "=" not in line:
            msg = f"{where}:{i}: expected a line 'class = action' (e.g. cup = Hold(cup)), found {raw.strip()!r}"
            raise ConfigError(msg)
        cls, action = parse_map_item(line, where=f"{where}:{i}")
        if cls in actions:
            msg = f"{where}:{i}: class {cls!r} mapped twice (first at {origins[cls]})"
            raise ConfigError(msg)
        actions[cls] = action
        origins[cls] = f"{where}:{i}"
    if not actions:
        msg = f"{where}: expected at least one line 'class = action', found none"
        raise ConfigError(msg)
    return _build(where, {"actions": actions, "default": None}, origins)


def _from_yaml(text: str, where: str) -> ActionMapping:
    from parc.yamllines import load_with_lines  # bounded: no alias bomb, no deep nesting (issue 14)

    data, paths = load_with_lines(text, where, error=ConfigError)
    if not isinstance(data, Mapping) or not data:
        msg = f"{where}: expected a mapping (class: action, or hands/actions/default/ignore), found {data!r}"
        raise ConfigError(msg)
    lines: dict[str, int] = {}  # top-level key → line, and "actions.<class>" → line
    for p, line in paths.items():
        if len(p) == 1:
            lines[p[0]] = line
        elif len(p) == 2 and p[0] == "actions" and isinstance(data.get("actions"), Mapping):
            lines[f"actions.{p[1]}"] = line
    full_keys = {"hands", "actions", "default", "ignore", "only"}
    if set(map(str, data)) & full_keys:
        unknown = [str(k) for k in data if str(k) not in full_keys]
        if unknown:
            k = unknown[0]
            msg = f"{where}:{lines.get(k, 1)}: unknown key {k!r}; expected some of {sorted(full_keys)}"
            raise ConfigError(msg)
        acts = data.get("actions") or {}
        origins = (
            {str(c): f"{where}:{lines.get(f'actions.{c}', lines.get('actions', 1))}" for c in acts}
            if isinstance(acts, Mapping)
            else {}
        )
        return _build(where, dict(data), origins)
    actions: dict[str, str] = {}
    origins = {}
    for c, a in data.items():
        line = lines.get(str(c), 1)
        if not isinstance(a, str) or not a.strip():
            msg = f"{where}:{line}: class {c!r}: expected an action symbol such as 'Hold({c})', found {a!r}"
            raise ConfigError(msg)
        actions[str(c)] = a.strip()
        origins[str(c)] = f"{where}:{line}"
    return _build(where, {"actions": actions, "default": None}, origins)


def _build(where: str, data: Mapping[str, Any], origins: Mapping[str, str]) -> ActionMapping:
    m = ActionMapping.from_dict(data, where=where)
    return ActionMapping(m.hands, m.actions, m.default, m.ignore, m.only, origins=dict(origins))


def resolve_mapping(
    data: Mapping[str, Any] | str | None, *, where: str = "mapping", base_dir: Path | None = None
) -> ActionMapping:
    """The configuration's ``mapping`` as an :class:`ActionMapping`.

    ``None`` / ``{}``: the default mapping; a string: a shipped mapping name or a mapping file; a mapping
    with ``from: NAME_OR_FILE``: that mapping, with the other keys laid over it (``actions`` added, the
    others replaced); any other mapping: :meth:`ActionMapping.from_dict`.
    """
    if data is None:
        return ActionMapping()
    if isinstance(data, str):
        return load_mapping_file(data, base_dir=base_dir)
    if not isinstance(data, Mapping):
        msg = f"{where}: expected a mapping, a mapping file or a shipped mapping name, found {data!r}"
        raise ConfigError(msg)
    if _FROM not in data:
        return ActionMapping.from_dict(data, where=where)
    src = data[_FROM]
    if not isinstance(src, str) or not src:
        msg = f"{where}.from: expected a mapping file or one of {sorted(NAMED_MAPPINGS)}, found {src!r}"
        raise ConfigError(msg)
    base = load_mapping_file(src, base_dir=base_dir)
    rest = {k: v for k, v in data.items() if k != _FROM}
    if not rest:
        return base
    over = ActionMapping.from_dict({**base.to_dict(), **{k: v for k, v in rest.items() if k != "actions"}}, where=where)
    over = ActionMapping(over.hands, base.actions, over.default, over.ignore, over.only, origins=base.origins)
    extra = rest.get("actions") or {}
    if not isinstance(extra, Mapping):
        msg = f"{where}.actions: expected a mapping class name → action symbol, found {extra!r}"
        raise ConfigError(msg)
    return mapping_with_actions(over, {str(k): str(v) for k, v in extra.items()}, origin=f"{where}.actions or --map")


def mapping_config(
    base: Mapping[str, Any] | None, *, file: str | Path | None = None, items: Sequence[str] = ()
) -> dict[str, Any]:
    """The configuration's ``mapping`` after ``--map-file`` (replaces ``base``) and ``--map`` items (added on top).

    >>> mapping_config({}, file="coco-kitchen", items=["cup=Hold(mug)"])
    {'from': 'coco-kitchen', 'actions': {'cup': 'Hold(mug)'}}
    """
    out: dict[str, Any] = {"from": str(file)} if file is not None else dict(base or {})
    if items:
        pairs = dict(parse_map_item(it) for it in items)
        out["actions"] = {**dict(out.get("actions") or {}), **pairs}
    return out
