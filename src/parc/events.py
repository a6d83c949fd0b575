"""What the pipeline hands to sinks for every frame (:class:`FrameResult`), and the JSON records of its events
(:func:`header_record`, :func:`observation_record`, :func:`belief_record`): one shape on `parc run --json`,
in `events.jsonl` and from `parc recognize --json`, published as `docs/schema/events.schema.json`.

:class:`Affordance` is defined in :mod:`parc.perception.types` and re-exported here.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from parc.frames import Frame
from parc.perception.depth import DepthResult
from parc.perception.types import Affordance, Detections, Observation
from parc.recognition.belief import BeliefBlock, GoalBelief
from parc.recognition.float_text import reprs

__all__ = [
    "SCHEMA_VERSION",
    "Affordance",
    "FrameResult",
    "belief_line",
    "belief_record",
    "block_lines",
    "header_record",
    "observation_line",
    "observation_record",
    "record_line",
]


@dataclass(frozen=True, eq=False)
class FrameResult:
    """Everything PARC computed on one frame.

    ``activity`` is set on the frame where an activity was emitted (and ``belief`` is then the goal
    belief after it); ``belief`` otherwise carries the latest belief. ``timings_ms`` has one entry per
    stage. ``ground_truth`` is filled by sources that know it (the simulator). The activity stage's
    values: ``evidence`` (smoothed evidence per action), ``candidates`` (the open segment's P(A | ω)),
    ``depth`` (Algorithm 1's cells and kept masks; None without depth), ``flags`` (degraded modes met on
    this frame, sorted: ``no_depth``, ``depth_invalid``…). ``error``: what failed on this frame and was
    worked around (``detector: …``); ``final``: the extra result of an activity flushed at the end of a
    sequence (its frame was already written once).
    """

    frame: Frame
    detections: Detections
    affordances: tuple[Affordance, ...] = ()
    activity: Observation | None = None
    belief: GoalBelief | None = None
    timings_ms: dict[str, float] = field(default_factory=dict)
    ground_truth: dict[str, Any] | None = None
    evidence: Mapping[str, float] = field(default_factory=dict)
    candidates: Mapping[str, float] = field(default_factory=dict)
    depth: DepthResult | None = None
    flags: tuple[str, ...] = ()
    error: str | None = None
    final: bool = False



# -- the event records: one JSON shape per kind, whoever writes it (docs/schema/events.schema.json) ----------
#: Version of the event records (``header.schema``); 2 since PARC 0.3 (one shape on stdout and in files).
SCHEMA_VERSION = 2


def header_record(**fields: Any) -> dict[str, Any]:
    """The first record of a stream: ``schema``, ``parc`` (version), ``started_ns``, then ``fields`` (``source``,
    ``library`` {name, sha256}, ``detector``, ``mapping``, ``config``, ``choice``, … as the writer knows them)."""
    import time

    from parc import __version__

    return {"type": "header", "schema": SCHEMA_VERSION, "parc": __version__, "started_ns": time.time_ns(), **fields}


def observation_record(
    symbol: str, *, frame: int | None = None, t_ns: int | None = None, obs: Observation | None = None, **extra: Any
) -> dict[str, Any]:
    """An observed activity; from the pipeline (``obs``: its span and confidence) or a bare symbol (``parc
    recognize``: the span fields are null). ``extra``: ``scenario``, ``true_goal`` where known."""
    return {
        "type": "observation",
        "frame": frame,
        "t_ns": t_ns,
        "symbol": symbol,
        "confidence": obs.confidence if obs is not None else None,
        "t_start_ns": obs.t_start_ns if obs is not None else None,
        "t_end_ns": obs.t_end_ns if obs is not None else None,
        "frame_start": obs.frame_start if obs is not None else None,
        "frame_end": obs.frame_end if obs is not None else None,
        **extra,
    }


def belief_record(belief: GoalBelief, *, frame: int | None = None, t_ns: int | None = None, **extra: Any) -> dict[str, Any]:
    """A new goal belief (:meth:`GoalBelief.to_dict`) with the frame and time it was reached."""
    return {"type": "belief", "frame": frame, "t_ns": t_ns, **belief.to_dict(), **extra}


# -- the same records as JSON lines, fast: one observation of a long trace costs microseconds, not tens --------
def record_line(record: Mapping[str, Any]) -> str:
    """One record as the JSON line every PARC writer emits (compact, UTF-8 text kept, NaN refused), newline included."""
    return json.dumps(record, ensure_ascii=False, allow_nan=False, separators=(",", ":")) + "\n"


_encode_str = json.encoder.encode_basestring  # the C encoder of json.dumps(ensure_ascii=False)
_STR_CACHE: dict[str, str] = {}  # goal and action names, info keys: met once per record, encoded once
_STR_CACHE_MAX = 65_536
_BELIEF_KEYS = frozenset(
    ("type", "frame", "t_ns", "n_observations", "time_ns", "goals", "top_goal", "next_actions", "next_symbols")
) | frozenset(("flags", "explanations", "info"))
_OBS_HEAD = '{"type":"observation","frame":'
_OBS_TAIL = ',"confidence":null,"t_start_ns":null,"t_end_ns":null,"frame_start":null,"frame_end":null'


def _s(text: str) -> str:
    out = _STR_CACHE.get(text)
    if out is None:
        out = _encode_str(text)
        if len(_STR_CACHE) < _STR_CACHE_MAX:
            _STR_CACHE[text] = out
    return out


def _v(value: Any) -> str:
    """``json.dumps(value)`` (the writers' options) of one value; the common scalars without the encoder."""
    cls = type(value)
    if cls is float:
        if value - value == 0.0:  # finite (inf - inf and nan - nan are nan)
            return float.__repr__(value)
    elif cls is str:
        return _s(value)
    elif cls is int:
        return int.__repr__(value)
    elif value is None:
        return "null"
    return json.dumps(value, ensure_ascii=False, allow_nan=False, separators=(",", ":"))


def _extra(extra: Mapping[str, Any]) -> str:
    return "".join(f",{_s(k)}:{_v(v)}" for k, v in extra.items())


_OBS_LINES: dict[str, str] = {}  # symbol -> its observation line without frame, time or extras


def observation_line(symbol: str, *, frame: int | None = None, t_ns: int | None = None, **extra: Any) -> str:
    """``record_line(observation_record(symbol, frame=…, t_ns=…, **extra))`` (a bare symbol), built directly."""
    if not extra and frame is None and t_ns is None:
        line = _OBS_LINES.get(symbol)
        if line is not None:
            return line
    if _BELIEF_KEYS.intersection(extra) or "symbol" in extra or type(symbol) is not str:
        return record_line(observation_record(symbol, frame=frame, t_ns=t_ns, **extra))
    line = f"{_OBS_HEAD}{_v(frame)},\"t_ns\":{_v(t_ns)},\"symbol\":{_s(symbol)}{_OBS_TAIL}{_extra(extra)}}}\n"
    if not extra and frame is None and t_ns is None and len(_OBS_LINES) < _STR_CACHE_MAX:
        _OBS_LINES[symbol] = line
    return line


_frepr = float.__repr__  # what json.dumps writes for a finite float
_KEYS: dict[tuple[str, ...], tuple[str, ...]] = {}  # goal names (or info keys) -> their encoded '"name":' prefixes
_PAIR: dict[str, str] = {}  # action name -> '["name",'
_SCALAR = frozenset((float, int, str, type(None)))  # info values written here (others: the encoder)


def _prefixes(names: tuple[str, ...]) -> tuple[str, ...]:
    keys = _KEYS.get(names)
    if keys is None:
        keys = tuple(_s(g) + ":" for g in names)
        if len(_KEYS) < 256:
            _KEYS[names] = keys
    return keys


def _pairs(pairs: tuple[tuple[str, float], ...]) -> str:
    out = []
    for a, p in pairs:
        head = _PAIR.get(a)
        if head is None:
            head = "[" + _s(a) + ","
            if len(_PAIR) < _STR_CACHE_MAX:
                _PAIR[a] = head
        out.append(head + _frepr(p) + "]")
    return ",".join(out)


_TEMPLATES: dict[tuple[Any, ...], str] = {}  # the shape of a record -> its %-template ('' : not templated)
_FLOAT = frozenset((float,))
_SLOT = {float: "%r", int: "%d", str: "%s", type(None): "null"}  # info values in a template (%r of a float is its repr)


def _esc(text: str) -> str:
    return text.replace("%", "%%")


def _template(b: GoalBelief, key: tuple[Any, ...]) -> str:
    """The %-template of records shaped like ``b`` (its goals, flags, numbers of next actions and symbols, info keys
    and value types): the fixed text encoded once, a slot per number and per name; '' when a value type has no slot."""
    if not all(t in _SLOT for t in key[5]) or type(b.n_observations) is not int or any(type(k) is not str for k in b.info):
        return ""
    goals = ",".join(_esc(_s(g)) + ":%r" for g in b.goals)
    flags = "[" + ",".join([_esc(_s(f)) for f in sorted(b.flags)]) + "]"
    info = ",".join(_esc(_s(k)) + ":" + _SLOT[t] for k, t in zip(key[4], key[5], strict=True))
    return (
        '{"type":"belief","frame":null,"t_ns":null,"n_observations":%d,"time_ns":null,"goals":{' + goals + "},"
        '"top_goal":%s,"next_actions":[' + ",".join(["[%s,%r]"] * key[2]) + '],"next_symbols":['
        + ",".join(["[%s,%r]"] * key[3]) + '],"flags":' + flags + ',"explanations":[],"info":{' + info + "}}\n"
    )


def _template_line(b: GoalBelief) -> str | None:
    """``belief_line(b)`` of a record without frame, times, extras or explanations, or None (not of that shape,
    a number that is not a finite float): the caller's general path."""
    probs, na, ns, info = b.probabilities, b.next_actions, b.next_symbols, b.info
    if len(probs) != len(b.goals) or not probs:
        return None
    nums = [*probs, *[p for _, p in na], *[p for _, p in ns]]
    vals = tuple(info.values())
    if not _FLOAT.issuperset(map(type, nums)):
        return None
    key = (b.goals, b.flags, len(na), len(ns), tuple(info), tuple(map(type, vals)))
    tmpl = _TEMPLATES.get(key)
    if tmpl is None:
        tmpl = _template(b, key)
        if len(_TEMPLATES) < 4096:
            _TEMPLATES[key] = tmpl
    if not tmpl:
        return None
    total = sum(nums) + sum([v for v in vals if type(v) is float])
    if total - total != 0.0:  # an infinity or a NaN (or finite numbers whose sum overflows): the encoder decides
        return None
    args: list[Any] = [b.n_observations, *probs, _s(b.goals[probs.index(max(probs))])]
    for a, p in na:
        args += (_s(a), p)
    for a, p in ns:
        args += (_s(a), p)
    args += [_s(v) if type(v) is str else v for v in vals if v is not None]
    return tmpl % tuple(args)


def belief_line(
    belief: GoalBelief, *, frame: int | None = None, t_ns: int | None = None, explanations: bool = True, **extra: Any
) -> str:
    """``record_line(belief_record(belief, …))`` built directly, the same text (the test suite compares them);
    ``explanations=False`` writes ``"explanations":[]``.

    The cost of one line is that of its float reprs (the shortest that reads back, as ``json.dumps``): the
    names, keys and fixed parts are encoded once and cached; a record with anything unusual (a value that
    is not a finite float, int, string or None, a key of the record among the extras) takes the encoder."""
    b = belief
    if frame is None and t_ns is None and not extra and b.time_ns is None and not (explanations and b.explanations):
        line = _template_line(b)  # the common record of a bare stream: one %-format of a cached template
        if line is not None:
            return line
    probs, na, ns, info = b.probabilities, b.next_actions, b.next_symbols, b.info
    vals = tuple(info.values())
    try:  # every number a finite float (the sum of finite floats is finite but for an overflow: the encoder)
        if not {type(p) for p in probs} <= {float} or not {type(p) for _, p in na} | {type(p) for _, p in ns} <= {float}:
            raise TypeError
        total = sum(probs) + sum(p for _, p in na) + sum(p for _, p in ns) + sum(v for v in vals if type(v) is float)
    except TypeError:
        total = math.nan
    if (
        total - total != 0.0
        or not {type(v) for v in vals} <= _SCALAR
        or len(probs) != len(b.goals)
        or (extra and (_BELIEF_KEYS.intersection(extra) or not {type(v) for v in extra.values()} <= _SCALAR))
    ):
        d = belief_record(b, frame=frame, t_ns=t_ns, **extra)
        if not explanations:
            d["explanations"] = []
        return record_line(d)  # (refuses NaN and infinities, like every writer)
    goals = ",".join(map(str.__add__, _prefixes(b.goals), map(_frepr, probs)))
    top = b.goals[probs.index(max(probs))] if probs else b.top_goal  # (the first of the most probable)
    expl = _v([h.to_dict() for h in b.explanations]) if explanations and b.explanations else "[]"
    flags = "[" + ",".join([_s(f) for f in sorted(b.flags)]) + "]" if b.flags else "[]"
    info_text = ",".join(map(str.__add__, _prefixes(tuple(info)), map(_v, vals)))
    return (
        f'{{"type":"belief","frame":{_v(frame)},"t_ns":{_v(t_ns)},"n_observations":{_v(b.n_observations)},'
        f'"time_ns":{_v(b.time_ns)},"goals":{{{goals}}},"top_goal":{_s(top)},'
        f'"next_actions":[{_pairs(na)}],"next_symbols":[{_pairs(ns)}],"flags":{flags},'
        f'"explanations":{expl},"info":{{{info_text}}}{_extra(extra) if extra else ""}}}\n'
    )


# -- a block's lines from its columns (parc recognize --json on a long trace): no GoalBelief built --------------
def block_lines(
    symbols: Sequence[str], beliefs: Sequence[GoalBelief], *, explanations: bool = True, **extra: Any
) -> str:
    """The observation and belief lines of a block, in order: for each symbol ``observation_line(symbol, **extra)``
    (none for an empty symbol), then ``belief_line(belief, explanations=…, **extra)`` — the same text. A
    :class:`~parc.recognition.belief.BeliefBlock` is written from its columns, one %-format per record with
    every name, key and constant pre-encoded (the test suite compares it with the per-belief path)."""
    if isinstance(beliefs, BeliefBlock):
        text = _columns_lines(symbols, beliefs, extra)
        if text is not None:
            return text
    parts = []
    for sym, b in zip(symbols, beliefs, strict=True):
        if sym:
            parts.append(observation_line(sym, **extra))
        parts.append(belief_line(b, explanations=explanations, **extra))
    return "".join(parts)


_INFO_BASE = frozenset(("recognizer", "n_states", "log_evidence", "p_finished", "p_end"))
_BLOCK_TEMPLATES: dict[tuple[Any, ...], str] = {}


def _finite_scalars(values: Any) -> bool:
    for v in values:
        t = type(v)
        if t is float:
            if v - v != 0.0:
                return False
        elif t is not str and t is not int and v is not None:
            return False
    return True


def _block_template(bb: BeliefBlock, code: int, head: str, tail: str) -> str:
    """The %-template of one record pair of ``bb`` whose flags and present next actions / symbols ``code`` gives
    (bit 0 unexplained, bit 1 finished, then one bit per action slot, then one per symbol slot): the observation
    line's slot, then the belief record with a slot per number (its text) and per name, absent pairs as empty slots."""
    key = (bb.goals, bb.recognizer, code, head, tail)
    tmpl = _BLOCK_TEMPLATES.get(key)
    if tmpl is not None:
        return tmpl
    k = bb.act_idx.shape[1]
    flags = set()
    if code & 1:
        flags.add("unexplained")
    if code & 2:
        flags.add("finished")
    if bb.truncated:
        flags.add("truncated")

    def pairs(bits: int) -> str:
        out, first = "", True
        for i in range(k):
            if bits >> i & 1:
                out += ("" if first else ",") + "[%s,%s]"
                first = False
            else:
                out += "%.0s%.0s"  # an absent pair: its two arguments write nothing
        return out

    goals = ",".join(_esc(_s(g)) + ":%s" for g in bb.goals)
    tmpl = (
        '%s{"type":"belief","frame":null,"t_ns":null,"n_observations":%d,"time_ns":null,"goals":{' + goals + "},"
        '"top_goal":%s,"next_actions":[' + pairs(code >> 2) + '],"next_symbols":[' + pairs(code >> (2 + k))
        + '],"flags":[' + ",".join([_esc(_s(f)) for f in sorted(flags)]) + '],"explanations":[],"info":{'
        + _esc('"recognizer":' + _s(bb.recognizer)) + ',"n_states":%d,"log_evidence":%s,"p_finished":%s,"p_end":%s'
        + _esc(head) + "}" + _esc(tail) + "}\n"
    )
    if len(_BLOCK_TEMPLATES) < 4096:
        _BLOCK_TEMPLATES[key] = tmpl
    return tmpl


def _columns_lines(symbols: Sequence[str], bb: BeliefBlock, extra: Mapping[str, Any]) -> str | None:
    """The lines of ``bb`` from its columns, or None where a record is not of the common shape (a time, an empty
    symbol, no goal, a number that is not finite, an unusual extra): the per-belief path then writes them."""
    import numpy as np

    m = len(bb)
    info = bb.info_extra
    if (
        m != len(symbols)
        or bb.time_ns is not None
        or not bb.goals
        or not all(symbols)
        or _INFO_BASE.intersection(info)
        or _BELIEF_KEYS.intersection(extra)
        or "symbol" in extra
        or not _finite_scalars(info.values())
        or not _finite_scalars(extra.values())
        or any(type(s) is not str for s in symbols)
        or any(type(x) is not str for x in info)
    ):
        return None
    floats = (bb.g, bb.act_val, bb.sym_val, bb.p_finished, bb.p_end, np.asarray(bb.log_evidence, dtype=float))
    if not all(bool(np.isfinite(a).all()) for a in floats):
        return None
    k = bb.act_idx.shape[1]
    code = bb.unexplained.astype(np.int64) + 2 * bb.finished.astype(np.int64)
    if k:
        w = np.int64(1) << np.arange(k, dtype=np.int64)
        code += ((bb.act_idx >= 0) @ w) << 2
        code += ((bb.sym_idx >= 0) @ w) << (2 + k)
    head = "".join(f",{_s(key)}:{_v(v)}" for key, v in info.items())
    tail = _extra(extra)
    names = np.array([*[_s(t) for t in bb.terminals], ""], dtype=object)  # index -1: an absent pair's name
    goal_names = np.array([_s(g) for g in bb.goals], dtype=object)
    n_goals = len(bb.goals)
    cols = 3 + n_goals + 4 * k + 4
    # every number's text in one call (float_text: compiled where it can be, repr's text either way)
    nums = np.concatenate(
        [bb.g, bb.act_val, bb.sym_val, np.column_stack([bb.log_evidence, bb.p_finished, bb.p_end])], axis=1
    )
    text = np.array(reprs(nums.ravel()), dtype=object).reshape(m, nums.shape[1])
    args = np.empty((m, cols), dtype=object)
    args[:, 0] = [observation_line(s, **extra) for s in symbols]
    args[:, 1] = range(bb.n0 + 1, bb.n0 + m + 1)
    args[:, 2 : 2 + n_goals] = text[:, :n_goals]
    args[:, 2 + n_goals] = goal_names[np.argmax(bb.g, axis=1)]  # the first of the most probable
    c, t = 3 + n_goals, n_goals
    args[:, c : c + 2 * k : 2] = names[bb.act_idx]
    args[:, c + 1 : c + 2 * k : 2] = text[:, t : t + k]
    c, t = c + 2 * k, t + k
    args[:, c : c + 2 * k : 2] = names[bb.sym_idx]
    args[:, c + 1 : c + 2 * k : 2] = text[:, t : t + k]
    c, t = c + 2 * k, t + k
    args[:, c] = bb.n_states.tolist()
    args[:, c + 1 : c + 4] = text[:, t : t + 3]
    codes = code.tolist()
    templates = {x: _block_template(bb, x, head, tail) for x in set(codes)}
    return "".join(map(templates.__getitem__, codes)) % tuple(args.ravel().tolist())  # one format for the block
