"""Which column of a file is which channel: the user's channel map (TOML) and the names
loggers use, matched against a file's header."""

from __future__ import annotations

import difflib
import os
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ocp.errors import InputError
from mintime.logs.channels import (ALIASES, CHANNELS, REQUIRED, REQUIRED_ONE_OF, _ALIAS_LOOKUP,
                                   _CHANNEL_KEYS, _accepted_units, _canonical_unit, _cut,
                                   _name_key, _shown)
from mintime.logs.series import _Report
from mintime.logs.source import _read_bytes


MAP_MAX_BYTES = 1e6  # a channel map is a few lines of TOML
SCALE_RANGE = (1e-9, 1e9)  # magnitude of a channel map's scale: a sign, a gain, a motion ratio


def _map_scale(key: str, scale: Any, where: str) -> float:
    """A channel map entry's scale as a float; an InputError unless a number in range."""
    lo, hi = SCALE_RANGE
    try:
        ok = not isinstance(scale, bool) and isinstance(scale, (int, float)) and lo <= abs(
            float(scale)) <= hi
    except OverflowError:  # an integer no float can hold
        ok = False
    if not ok:
        raise InputError(f"{where}: [channels] {_shown(key)}: scale = {_shown(scale)} must be a "
                         f"finite, nonzero number of magnitude {lo:g} to {hi:g} (-1.0 flips the "
                         f"sign)")
    return float(scale)


def _map_entry(key: str, value: Any, where: str) -> dict[str, Any]:
    """One channel-map entry checked: ``{'channel', 'unit' (or None), 'scale'}``."""
    if isinstance(value, str):
        value = {"channel": value}
    if not isinstance(value, dict):
        raise InputError(f"{where}: [channels] {_shown(key)} = {_shown(value)}: write a channel "
                         f'name or a table {{ channel = "speed", unit = "km/h", scale = 1.0 }}')
    unknown = sorted(str(k) for k in set(value) - {"channel", "unit", "scale"})
    if unknown:
        raise InputError(f"{where}: [channels] {_shown(key)}: unknown key(s) "
                         f"{_cut(', '.join(unknown))}; allowed: channel, unit, scale")
    channel = value.get("channel")
    if not isinstance(channel, str) or channel not in CHANNELS:
        close = difflib.get_close_matches(str(channel)[:100], list(CHANNELS), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close and isinstance(channel, str) else ""
        what = "no channel" if channel is None else f"unknown channel {_shown(channel)}"
        raise InputError(f"{where}: [channels] {_shown(key)}: {what}{hint}; mintime channels: "
                         f"{', '.join(CHANNELS)}")
    unit = value.get("unit")
    if unit is not None and (not isinstance(unit, str) or _canonical_unit(channel, unit) is None):
        raise InputError(f"{where}: [channels] {_shown(key)}: unknown unit {_shown(unit)} for "
                         f"{channel}; accepted: {', '.join(_accepted_units(channel))}")
    return {"channel": channel, "unit": unit, "scale": _map_scale(key, value.get("scale", 1.0),
                                                                  where)}


def _map_table(data: dict, where: str) -> dict[str, dict[str, Any]]:
    """The checked ``[channels]`` table of a parsed channel map."""
    extra = sorted(str(k) for k in set(data) - {"channels"})
    if extra:
        raise InputError(f"{where}: unknown table or key(s) {_cut(', '.join(extra))}; a "
                         f"channel map has one [channels] table")
    table = data.get("channels")
    if not isinstance(table, dict):
        raise InputError(f'{where}: no [channels] table; write e.g. [channels] "Ground Speed" = '
                         f'{{ channel = "speed", unit = "km/h" }}')
    return {str(k): _map_entry(str(k), v, where) for k, v in table.items()}


def read_channel_map(path: str | os.PathLike) -> dict[str, dict[str, Any]]:
    """Read a TOML channel map: which file column is which mintime channel.

    Parameters
    ----------
    path : str or PathLike
        A TOML file with one ``[channels]`` table whose keys are column names and whose values
        are a channel name (``"Steer" = "steering_wheel_angle"``, unit from the file) or a table
        ``{ channel = "ay", unit = "g", scale = -1.0 }`` (``unit`` overrides the file's, ``scale``
        multiplies after the unit conversion: a sign flip or a gain).

    Returns
    -------
    dict
        Column name -> ``{'channel': str, 'unit': str or None, 'scale': float}``.

    Raises
    ------
    InputError
        The file cannot be read, is not TOML, or an entry names an unknown channel or unit.
    """
    p = Path(path)
    where = f"channel map {p}"
    raw = _read_bytes(p, where=where, max_bytes=MAP_MAX_BYTES)
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise InputError(f"{where}: not UTF-8 text (byte 0x{raw[e.start]:02x} at offset "
                         f"{e.start}); save it as UTF-8") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise InputError(f"{where}: not valid TOML: {e}") from None
    except RecursionError:
        raise InputError(f"{where}: not valid TOML: arrays or tables nested too deeply; a "
                         f"channel map is one [channels] table of names and inline "
                         f"tables") from None
    return _map_table(data, where)


def _as_map(channel_map: Any) -> dict[str, dict[str, Any]]:
    """A channel map given as a path, a :func:`read_channel_map` result or ``None``."""
    if channel_map is None:
        return {}
    if isinstance(channel_map, (str, os.PathLike)):
        return read_channel_map(channel_map)
    if isinstance(channel_map, dict):
        table = channel_map.get("channels", channel_map)
        return _map_table({"channels": table}, "channel map")
    raise InputError(f"channel_map must be a TOML file path or a dict, not {_shown(channel_map)}")


@dataclass
class _Pick:
    """The column chosen for one channel."""

    index: int
    name: str
    entry: dict[str, Any] | None  # the channel map's entry, if the map named it


def _match(name: str, cmap_keys: dict[str, tuple[int, dict]]) -> tuple[str, tuple, dict] | None:
    """(channel, priority, map entry) of one column, or None when it is no channel."""
    key = _name_key(name)
    if key in cmap_keys:
        order, entry = cmap_keys[key]
        return entry["channel"], (0, order), entry
    if key in _CHANNEL_KEYS:
        return _CHANNEL_KEYS[key], (1, 0), None
    if key in _ALIAS_LOOKUP:
        channel, rank = _ALIAS_LOOKUP[key]
        return channel, (2, rank), None
    return None


def _pick_columns(names: list[str], cmap: dict, where: str,
                  rep: _Report) -> dict[str, _Pick]:
    """The column of each channel found, by map, mintime name and alias (see the module doc)."""
    cmap_keys = {_name_key(k): (i, e) for i, (k, e) in enumerate(cmap.items())}
    found: dict[str, list[tuple[tuple, int, dict | None]]] = {}
    used_keys = set()
    for i, name in enumerate(names):
        hit = _match(name, cmap_keys)
        if hit is None:
            continue
        channel, prio, entry = hit
        if entry is not None:
            used_keys.add(_name_key(name))
        found.setdefault(channel, []).append((prio, i, entry))
    for key, (order, _) in cmap_keys.items():
        if key not in used_keys:
            rep.warn(f"{where}: channel map key {_shown(list(cmap)[order])} matches no column")
    picks = {}
    for channel, cands in found.items():
        cands.sort(key=lambda c: (c[0], c[1]))
        prio, i, entry = cands[0]
        picks[channel] = _Pick(i, names[i], entry)
        rivals = [c for c in cands[1:] if c[0][0] == prio[0]]  # as good a match as the winner
        if rivals:
            others = _cut(", ".join(_shown(names[c[1]]) for c in rivals), 300)
            rep.warn(f"{where}: {channel}: using column {_shown(names[i])}; also found {others} "
                     f"(not used; a channel map chooses)")
    return picks


def _check_required(picks: dict, names: list[str], where: str) -> None:
    """An InputError naming the missing required channels, with close matches in the file."""
    missing = [c for c in REQUIRED if c not in picks]
    if not any(c in picks for c in REQUIRED_ONE_OF):
        missing.append(" or ".join(REQUIRED_ONE_OF))
    if not missing:
        return
    unused = [n for i, n in enumerate(names) if i not in {p.index for p in picks.values()}]
    by_key = {_name_key(n): n for n in unused}
    guesses = []
    for m in missing:
        for channel in m.split(" or "):
            for alias in (channel, *ALIASES.get(channel, ())):
                for k in difflib.get_close_matches(_name_key(alias), list(by_key), n=1, cutoff=0.7):
                    if by_key[k] not in guesses:
                        guesses.append(by_key[k])
    listed = ", ".join(_shown(n, 40) for n in names[:40]) + (", ..." if len(names) > 40 else "")
    hint = f" did you mean {', '.join(_shown(g, 40) for g in guesses[:5])}?" if guesses else ""
    raise InputError(f"{where}: no channel for {', '.join(missing)}; the file has {listed}.{hint} "
                     f"Map it in a channel map (--channels map.toml): [channels] "
                     f'"<column>" = {{ channel = "{missing[0].split(" or ")[0]}", unit = "..." }}')
