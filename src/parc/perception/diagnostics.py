"""No silent nothing: say why perception cannot, or did not, observe any activity.

Two messages, each naming what the user needs to fix it (the detector's classes, the classes seen, the
mapping's hand classes and the plan library's terminals); the pipeline collects them
(:attr:`parc.pipeline.Pipeline.warnings`) and ``parc run`` prints them on stderr:

- :func:`mapping_warning` — before a run: no class of the detector maps to a terminal of the library, so no
  activity can ever be observed;
- :func:`no_activity_warning` — after a run: frames were processed and no activity was observed.

>>> from parc.perception.mapping import ActionMapping
>>> print(mapping_warning(ActionMapping(), ["Hold(mug)"], ["hand", "cup"]))  # doctest: +NORMALIZE_WHITESPACE
no class of the detector maps to a terminal of the plan library, so no activity can be observed: detector
classes ['hand', 'cup'] (hands: ['hand']) give ['Hold(cup)']; the library's terminals are ['Hold(mug)'] (map
classes with --map CLASS=ACTION or --map-file)
"""

from __future__ import annotations

from collections.abc import Collection, Mapping, Sequence

from parc.perception.mapping import ActionMapping

__all__ = ["mapping_warning", "no_activity_warning"]

_MAX_LISTED = 20


def _listed(items: Sequence[str]) -> str:
    more = f" … (+{len(items) - _MAX_LISTED})" if len(items) > _MAX_LISTED else ""
    return f"{list(items[:_MAX_LISTED])}{more}"


def _hint(mapping: ActionMapping, terminals: Sequence[str], classes: Sequence[str]) -> str:
    for c in classes:
        if not mapping.is_hand(c):
            for t in terminals:
                if c.lower() in t.lower():
                    return f", e.g. --map {c}={t}"
    return ""


def mapping_warning(mapping: ActionMapping, terminals: Collection[str], classes: Sequence[str]) -> str | None:
    """The message when no class of ``classes`` (the detector's) maps to one of ``terminals``; else None."""
    terms = sorted(terminals)
    if any(mapping.action_for(c) in terminals for c in classes):
        return None
    given = sorted({a for c in classes if (a := mapping.action_for(c)) is not None})
    return (
        f"no class of the detector maps to a terminal of the plan library, so no activity can be observed: "
        f"detector classes {_listed(list(classes))} (hands: {list(mapping.hands)}) give {_listed(given)}; "
        f"the library's terminals are {_listed(terms)} (map classes with --map CLASS=ACTION or --map-file"
        f"{_hint(mapping, terms, classes)})"
    )


def no_activity_warning(
    mapping: ActionMapping, terminals: Collection[str], classes_seen: Mapping[str, int], frames: int
) -> str:
    """The message after ``frames`` frames without any observed activity; ``classes_seen``: class → boxes."""
    terms = sorted(terminals)
    seen = sorted(classes_seen.items(), key=lambda kv: (-kv[1], kv[0]))
    if not seen:
        what = "the detector found nothing"
    else:
        parts = []
        for c, n in seen[:_MAX_LISTED]:
            a = mapping.action_for(c)
            role = "hand" if mapping.is_hand(c) else (f"→ {a}" if a in terminals else "no terminal")
            parts.append(f"{c} ×{n} ({role})")
        more = f", … (+{len(seen) - _MAX_LISTED})" if len(seen) > _MAX_LISTED else ""
        what = "classes seen: " + ", ".join(parts) + more
    hands_seen = any(mapping.is_hand(c) for c in classes_seen)
    objects_seen = any(mapping.action_for(c) in terminals for c in classes_seen)
    if not hands_seen:
        why = f"no hand (classes {list(mapping.hands)}) was detected"
    elif not objects_seen:
        why = "no detected object maps to a terminal of the library"
    else:
        why = "hands and mapped objects were seen but never close enough, or long enough, to make an activity"
    return f"no activity observed in {frames} frames: {why}; {what}; the library's terminals are {_listed(terms)}"
