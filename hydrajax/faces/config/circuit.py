"""``[circuit]`` TOML table → validated :class:`~hydrajax.systems.netlist.Netlist`.

A circuit table has the circuit's ``rated_pressure``, its ``[circuit.fluid]``,
``[circuit.sources]`` (name = pressure), ``[circuit.nodes.NAME]`` (``volume``,
``initial_pressure``, optional fluid overrides) and ``[circuit.elements.NAME]``
(``kind``, one key per port naming a node or source, the kind's parameters as
quantities, and for a directional valve a ``[...command]`` table). Every
problem is one line ``FILE: circuit.key.path: what was expected``, all reported
together, before anything compiles.
"""

from __future__ import annotations

import math
from pathlib import Path

from ..._checks import ParameterError
from ...io.schema import ConfigError, read_toml
from ...systems.circuit import CircuitError
from ...systems.netlist import (
    CONTROLLERS,
    FLUID,
    KINDS,
    NEEDED,
    NODE,
    REFERENCES,
    SIGNALS,
    ControllerSpec,
    ElementSpec,
    Netlist,
)
from ...units import QuantityError, to_si

TOP_KEYS = {"rated_pressure", "fluid", "sources", "nodes", "elements", "controllers",
            "excitation", "period"}


class _Lines:
    def __init__(self, file: str, prefix: str):
        self.file, self.prefix, self.lines = file, prefix, []

    def add(self, key: str, message: str):
        self.lines.append(f"{self.file}: {self.prefix}{key}: {message}")


def _quantities(table: dict, params: dict, key: str, out: _Lines, *, skip=()) -> dict:
    """SI values of ``table``'s entries for the parameters ``params`` (name →
    (unit, default, what)), with the defaults filled in; a line per problem."""
    values = {}
    for name, raw in table.items():
        if name in skip:
            continue
        if name not in params:
            out.add(f"{key}.{name}", "unknown parameter; expected one of: "
                                     + ", ".join(sorted(set(params) | set(skip))))
            continue
        unit = params[name][0]
        if name == "vapour_pressure" and raw == "none":
            values[name] = -math.inf  # no cavitation floor (the thesis's chambers)
            continue
        try:
            values[name] = to_si(raw, unit)
        except QuantityError as err:
            out.add(f"{key}.{name}", f"{err} [{params[name][2]}]")
    for name, (unit, default, what) in params.items():
        if name in values or name in table:
            continue
        if default is NEEDED:
            out.add(f"{key}.{name}", f"required parameter missing ({what} [{unit}])")
        elif default is not None:  # None: optional, absent unless given
            values[name] = default
    return values


def read_circuit(table, file: str | Path, prefix: str = "circuit.", *,
                 driven: bool = False) -> tuple[Netlist, dict]:
    """The netlist of a ``[circuit]`` table, and the table's ``excitation``/
    ``period`` entries (how a sweep's time grid is measured). ``file`` names
    the file in messages; ``prefix`` is the table's key path in it. ``driven``:
    a record drives the valves (a diagnosis), so a valve needs no command."""
    out = _Lines(str(file), prefix)
    if not isinstance(table, dict):
        raise ConfigError(f"{file}: {prefix.rstrip('.')}: expected a table")
    for k in table:
        if k not in TOP_KEYS:
            out.add(k, f"unknown key; expected some of: {', '.join(sorted(TOP_KEYS))}")
    rated = None
    if "rated_pressure" not in table:
        out.add("rated_pressure", "required (the circuit's design pressure [Pa]: the pressure "
                                  "scale and the out-of-range limit)")
    else:
        try:
            rated = to_si(table["rated_pressure"], "Pa")
        except QuantityError as err:
            out.add("rated_pressure", str(err))
    fluid = _quantities(_table(table, "fluid", out), FLUID, "fluid", out)
    sources = {}
    for name, raw in _table(table, "sources", out).items():
        try:
            sources[name] = to_si(raw, "Pa")
        except QuantityError as err:
            out.add(f"sources.{name}", str(err))
    nodes = {}
    node_params = {**NODE, **{k: (u, None, w) for k, (u, _, w) in FLUID.items()}}
    for name, entries in _table(table, "nodes", out).items():
        if not isinstance(entries, dict):
            out.add(f"nodes.{name}", "expected a table (volume, initial_pressure)")
            continue
        given = _quantities(entries, node_params, f"nodes.{name}", out)
        nodes[name] = {k: v for k, v in given.items() if k in NODE or k in entries}
    known = set(nodes) | set(sources)
    elements = {}
    for name, entries in _table(table, "elements", out).items():
        spec = _element(name, entries, known, out)
        if spec is not None:
            elements[name] = spec
    controllers = {}
    for valve, entries in _table(table, "controllers", out).items():
        spec = _controller(valve, entries, elements, out)
        if spec is not None:
            controllers[valve] = spec
    for name, spec in elements.items():
        if (spec.kind == "directional_valve" and spec.command is None and name not in controllers
                and not driven):
            out.add(f"elements.{name}.command", "required: a table with kind = one of "
                                                f"{', '.join(sorted(SIGNALS))}, or a "
                                                f"[circuit.controllers.{name}] table")
    extra = {k: table[k] for k in ("excitation", "period") if k in table}
    if "excitation" in extra:
        e = extra["excitation"]
        if not (e in elements and elements[e].command == "sine"):
            out.add("excitation", f"the name of a directional valve with a sine command "
                                  f"(got {e!r})")
    if "period" in extra:
        try:
            extra["period"] = to_si(extra["period"], "s")
        except QuantityError as err:
            out.add("period", str(err))
    if out.lines:
        raise ConfigError("\n".join(out.lines))
    netlist = Netlist(nodes, sources, elements, fluid, rated, controllers)
    try:
        netlist.build()
    except (CircuitError, ParameterError) as err:
        text = str(err)
        if text.startswith(("elements.", "nodes.", "fluid")):
            path, message = text.split(": ", 1)
            out.add(path, message)
        else:
            out.lines.append(f"{file}: {prefix.rstrip('.')}: {text.removeprefix('Circuit: ')}")
        raise ConfigError("\n".join(out.lines)) from None
    return netlist, extra


def _table(table: dict, key: str, out: _Lines) -> dict:
    value = table.get(key, {})
    if not isinstance(value, dict):
        out.add(key, "expected a table")
        return {}
    return value


def _element(name: str, entries, known: set, out: _Lines) -> ElementSpec | None:
    key = f"elements.{name}"
    if not isinstance(entries, dict):
        out.add(key, "expected a table with a kind")
        return None
    kind_name = entries.get("kind")
    if kind_name not in KINDS:
        out.add(f"{key}.kind", f"expected one of: {', '.join(sorted(KINDS))} (got {kind_name!r})")
        return None
    kind = KINDS[kind_name]
    ports = {}
    for role in kind.port_roles:
        node = entries.get(role)
        if node is None:
            out.add(f"{key}.{role}", f"port {role!r} of this {kind_name} is not connected; expected "
                                     f"the name of a node or source ({', '.join(sorted(known))})")
        elif node not in known:
            out.add(f"{key}.{role}", f"expected the name of a node or source "
                                     f"({', '.join(sorted(known))}) (got {node!r})")
        else:
            ports[role] = node
    static = {}
    for opt, (typ, default) in kind.static.items():
        value = entries.get(opt, default)
        if typ is bool:
            if not isinstance(value, bool):
                out.add(f"{key}.{opt}", f"expected true or false (got {value!r})")
        elif not (isinstance(value, typ) and not isinstance(value, bool) and value >= 1):
            out.add(f"{key}.{opt}", f"expected an integer >= 1 (got {value!r})")
        static[opt] = value
    skip = ("kind", *kind.port_roles, *kind.static, "command")
    values = _quantities(entries, kind.parameters, key, out, skip=skip)
    command, command_values = None, {}
    if kind_name == "directional_valve" and "command" in entries:
        cmd = entries.get("command")
        if not isinstance(cmd, dict) or cmd.get("kind") not in SIGNALS:
            out.add(f"{key}.command", f"expected a table with kind = one of "
                                      f"{', '.join(sorted(SIGNALS))} (got {cmd!r})")
        else:
            command = cmd["kind"]
            command_values = _quantities(cmd, SIGNALS[command][0], f"{key}.command", out,
                                         skip=("kind",))
    elif "command" in entries:
        out.add(f"{key}.command", f"a {kind_name} takes no command")
    if len(ports) != len(kind.port_roles):
        return None
    return ElementSpec(kind_name, ports, values, static, command, command_values)


def _controller(valve: str, entries, elements: dict, out: _Lines) -> ControllerSpec | None:
    key = f"controllers.{valve}"
    if not isinstance(entries, dict):
        out.add(key, "expected a table with a kind")
        return None
    if valve not in elements or elements[valve].kind != "directional_valve":
        out.add(key, f"expected the name of a directional valve of the circuit (got {valve!r})")
        return None
    kind = entries.get("kind")
    if kind not in CONTROLLERS:
        out.add(f"{key}.kind", f"expected one of: {', '.join(sorted(CONTROLLERS))} (got {kind!r})")
        return None
    actuator = entries.get("actuator")
    if actuator not in elements or elements[actuator].kind != "cylinder":
        out.add(f"{key}.actuator", f"expected the name of the cylinder the controller positions "
                                   f"(got {actuator!r})")
        return None
    values = _quantities(entries, CONTROLLERS[kind], key, out,
                         skip=("kind", "actuator", "reference"))
    ref = entries.get("reference")
    if not isinstance(ref, dict) or ref.get("kind") not in REFERENCES:
        out.add(f"{key}.reference", f"expected a table with kind = one of "
                                    f"{', '.join(sorted(REFERENCES))} (got {ref!r})")
        return None
    ref_values = _quantities(ref, REFERENCES[ref["kind"]][0], f"{key}.reference", out,
                             skip=("kind",))
    return ControllerSpec(kind, actuator, values, ref["kind"], ref_values)


def read_circuit_file(path: str | Path) -> tuple[Netlist, dict]:
    """:func:`read_circuit` of the ``[circuit]`` table of a TOML file."""
    raw = read_toml(path)
    if "circuit" not in raw:
        raise ConfigError(f"{path}: circuit: required (a [circuit] table)")
    return read_circuit(raw["circuit"], path)
