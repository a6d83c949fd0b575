"""Which detected classes are hands and which object class stands for which action symbol.

An :class:`ActionMapping` is part of the configuration (YAML: :meth:`ActionMapping.to_dict` /
:meth:`ActionMapping.from_dict`) and is checked against a plan library's terminals with
:meth:`ActionMapping.check`.

>>> m = ActionMapping(hands=("hand",), actions={"cup": "Hold(mug)"})
>>> m.action_for("cup"), m.action_for("kettle"), m.action_for("hand"), m.is_hand("hand")
('Hold(mug)', 'Hold(kettle)', None, True)
"""

from __future__ import annotations

from collections.abc import Collection, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

from parc.errors import ConfigError

__all__ = ["ActionMapping", "MappingReport"]

_KEYS = ("hands", "actions", "default", "ignore", "only")


class _HasTerminals(Protocol):
    @property
    def terminals(self) -> tuple[str, ...]: ...


@dataclass(frozen=True)
class MappingReport:
    """What :meth:`ActionMapping.check` found.

    ``symbols``: class → action symbol for every class that produces a terminal of the library;
    ``ignored``: classes (of the given detector class list) whose action is not a terminal, so they never
    produce an activity; ``unmapped``: terminals that no class produces (perception can never observe them).
    """

    symbols: Mapping[str, str]
    ignored: tuple[str, ...] = ()
    unmapped: tuple[str, ...] = ()


@dataclass(frozen=True)
class ActionMapping:
    """Class → action configuration.

    - ``hands``: class names that are hands (the set Hₜ); every other class is an object (Oₜ).
    - ``actions``: explicit object class → action symbol (``{"cup": "Hold(mug)"}``).
    - ``default``: template for classes not in ``actions``; ``{class}`` is replaced by the class name
      (``"Hold({class})"``). ``None``: only the classes listed in ``actions`` produce actions.
    - ``ignore``: object classes that never produce an action (``person``, ``chair``, ``dining table``).
    - ``only``: when given, ``default`` applies to these classes only (an allow-list such as the COCO
      classes a hand holds in a kitchen); a class of it whose action is not a terminal of the library is
      simply never observed, while an explicit ``actions`` entry that is not a terminal is an error.
    - ``origins``: where each entry of ``actions`` was written (``file:line``, ``--map``), for messages; not
      part of the mapping's value (equality, ``to_dict``). See :mod:`parc.perception.mapping_io`.
    """

    hands: tuple[str, ...] = ("hand",)
    actions: Mapping[str, str] = field(default_factory=dict)
    default: str | None = "Hold({class})"
    ignore: tuple[str, ...] = ()
    only: tuple[str, ...] | None = None
    origins: Mapping[str, str] = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        if isinstance(self.hands, str):
            object.__setattr__(self, "hands", (self.hands,))
        object.__setattr__(self, "hands", tuple(str(h) for h in self.hands))
        object.__setattr__(self, "ignore", tuple(str(h) for h in self.ignore))
        if self.only is not None:
            object.__setattr__(self, "only", tuple(str(c) for c in self.only))
        object.__setattr__(self, "actions", {str(k): str(v) for k, v in dict(self.actions).items()})
        object.__setattr__(self, "origins", {str(k): str(v) for k, v in dict(self.origins).items()})
        if not self.hands:
            msg = "ActionMapping.hands: expected at least one hand class name, found none"
            raise ConfigError(msg)
        clash = sorted(set(self.hands) & set(self.actions))
        if clash:
            msg = f"ActionMapping.actions: classes {clash} are listed as hands and also mapped to actions"
            raise ConfigError(msg)
        if self.default is not None and "{class}" not in self.default:
            msg = f"ActionMapping.default: expected a template containing '{{class}}', found {self.default!r}"
            raise ConfigError(msg)

    def is_hand(self, class_name: str) -> bool:
        return class_name in self.hands

    def action_for(self, class_name: str) -> str | None:
        """The action symbol of an object class, or None (a hand, an ignored or an unmapped class)."""
        if class_name in self.hands or class_name in self.ignore:
            return None
        sym = self.actions.get(class_name)
        if sym is not None:
            return sym
        if self.default is None or (self.only is not None and class_name not in self.only):
            return None
        return self.default.replace("{class}", class_name)

    def symbols_for(self, classes: Iterable[str]) -> dict[str, str]:
        """class → action symbol for each class of ``classes`` that has one."""
        out: dict[str, str] = {}
        for c in classes:
            s = self.action_for(c)
            if s is not None:
                out[c] = s
        return out

    def check(
        self,
        library: _HasTerminals | Collection[str],
        *,
        classes: Iterable[str] | None = None,
        require_all: bool = False,
    ) -> MappingReport:
        """Check the mapping against a plan library (or its terminal symbols).

        Raises :class:`~parc.errors.ConfigError` when an explicitly mapped action is not a terminal of the
        library (listing every such symbol and the terminals), when ``classes`` (the detector's class list)
        is given and contains none of the hand classes, or — with ``require_all`` — when some terminal is
        produced by no class. Otherwise returns a :class:`MappingReport`.
        """
        terminals = tuple(library.terminals) if hasattr(library, "terminals") else tuple(library)  # type: ignore[union-attr]
        tset = set(terminals)
        unknown = sorted(
            {
                f"{c} → {s}" + (f" ({self.origins[c]})" if c in self.origins else "")
                for c, s in self.actions.items()
                if s not in tset
            }
        )
        if unknown:
            msg = (
                f"ActionMapping.actions: expected symbols that are terminals of the plan library, found unknown "
                f"{unknown}; the library's terminals are {sorted(tset)}"
            )
            raise ConfigError(msg)
        ignored: list[str] = []
        if classes is not None:
            cls = list(classes)
            if not any(h in cls for h in self.hands):
                msg = (
                    f"ActionMapping.hands: expected at least one of {list(self.hands)} among the detector's classes, "
                    f"found {cls[:20]}{' …' if len(cls) > 20 else ''} (without a hand class no affordance can be seen: "
                    f"set mapping.hands to the detector's hand class, e.g. [person] for a COCO model)"
                )
                raise ConfigError(msg)
            symbols = {}
            for c in cls:
                s = self.action_for(c)
                if s is None:
                    continue
                if s in tset:
                    symbols[c] = s
                else:
                    ignored.append(c)
        else:
            symbols = dict(self.actions)
            if self.default is not None:
                head, _, tail = self.default.partition("{class}")
                for t in terminals:
                    if t.startswith(head) and t.endswith(tail) and len(t) > len(head) + len(tail):
                        c = t[len(head) : len(t) - len(tail)]
                        if self.action_for(c) == t and c not in self.actions:
                            symbols[c] = t
        produced = set(symbols.values())
        unmapped = tuple(t for t in terminals if t not in produced)
        if require_all and unmapped:
            msg = (
                f"ActionMapping: expected every terminal of the plan library to be produced by some class, found "
                f"unmapped terminals {list(unmapped)}"
            )
            raise ConfigError(msg)
        return MappingReport(symbols, tuple(ignored), unmapped)

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "hands": list(self.hands),
            "actions": dict(self.actions),
            "default": self.default,
            "ignore": list(self.ignore),
        }
        if self.only is not None:
            out["only"] = list(self.only)
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, where: str = "mapping") -> ActionMapping:
        """Build from a configuration mapping; errors name ``where`` and the field."""
        if not isinstance(data, Mapping):
            msg = f"{where}: expected a mapping with keys {list(_KEYS)}, found {type(data).__name__}"
            raise ConfigError(msg)
        extra = sorted(set(data) - set(_KEYS))
        if extra:
            msg = f"{where}: unknown keys {extra}; expected some of {list(_KEYS)}"
            raise ConfigError(msg)
        hands = data.get("hands", ["hand"])
        if isinstance(hands, str):
            hands = [hands]
        if not isinstance(hands, list | tuple) or not all(isinstance(h, str) for h in hands):
            msg = f"{where}.hands: expected a list of class names, found {hands!r}"
            raise ConfigError(msg)
        actions = data.get("actions", {}) or {}
        if not isinstance(actions, Mapping) or not all(
            isinstance(k, str) and isinstance(v, str) for k, v in actions.items()
        ):
            msg = f"{where}.actions: expected a mapping class name → action symbol, found {actions!r}"
            raise ConfigError(msg)
        default = data.get("default", "Hold({class})")
        if default is not None and not isinstance(default, str):
            msg = f"{where}.default: expected a template string such as 'Hold({{class}})' or null, found {default!r}"
            raise ConfigError(msg)
        ignore = data.get("ignore", []) or []
        if isinstance(ignore, str):
            ignore = [ignore]
        if not isinstance(ignore, list | tuple) or not all(isinstance(h, str) for h in ignore):
            msg = f"{where}.ignore: expected a list of class names, found {ignore!r}"
            raise ConfigError(msg)
        only = data.get("only")
        if isinstance(only, str):
            only = [only]
        if only is not None and (not isinstance(only, list | tuple) or not all(isinstance(c, str) for c in only)):
            msg = f"{where}.only: expected a list of class names or null, found {only!r}"
            raise ConfigError(msg)
        return cls(tuple(hands), dict(actions), default, tuple(ignore), None if only is None else tuple(only))
