"""A model's variable table (a TOML file such as ``plant.toml``), read the same way for every model
the generic FMI layer hosts: its variables (outputs, inputs, parameters with their defaults and
checks), the relations between parameters, the event indicators, the continuous states with their
scales, and what its FMU offers (``[model]``). The FMU's C header and model description are
generated from it (``hydrocyl.fmu``); a model's Python side reads its defaults from it.
"""
from __future__ import annotations

import ast
import dataclasses
import math
import operator
import tomllib
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

# The checks every model's Real parameters may name (fmu_src/generic/variables.c has their C).
GENERIC_CHECKS = ("positive", "non_negative", "finite")
# The types of a parameter besides Real (a parameter's ``type``: one of these or the name of an
# ``[enumeration.NAME]`` table of the model): whole numbers and true/false, ints in the C code.
DISCRETE_TYPES = ("Integer", "Boolean")
# The comparison operators a relation may use, with the words of its error message.
RELATION_PHRASES = {">": "must exceed", ">=": "must be at least", "<": "must be below",
                    "<=": "must not exceed"}
_COMPARE = {">": float.__gt__, ">=": float.__ge__, "<": float.__lt__, "<=": float.__le__}
_OPERATORS = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul,
              ast.Div: operator.truediv}


@dataclass(frozen=True)
class Variable:
    """One FMI variable of a model.

    causality is ``"output"``, ``"input"`` or ``"parameter"``; ``start`` is the default (None for
    outputs); ``check`` says what initialization demands of a Real parameter; ``state`` marks the
    outputs that are continuous states (the state vector holds them in table order).

    ``type`` is FMI's: ``"Real"``, ``"Integer"``, ``"Boolean"`` or ``"Enumeration"`` (the last
    three parameters only, their start an int, a bool and an item's value); an Enumeration's
    ``declared_type`` names its type and ``items`` are its (name, value) pairs; an Integer's
    ``minimum`` and ``maximum`` bound it where given.
    """

    name: str
    causality: str
    unit: str | None  # (None: a discrete parameter, which has no unit)
    description: str
    start: float | None = None
    check: str | None = None
    source: str | None = None
    state: bool = False
    derivative_of: str | None = None
    type: str = "Real"
    declared_type: str | None = None
    items: tuple[tuple[str, int], ...] = ()
    minimum: int | None = None
    maximum: int | None = None

    @property
    def discrete(self) -> bool:
        """An Integer, Boolean or Enumeration (an int in the C code), not a Real."""
        return self.type != "Real"

    def allowed(self) -> str:
        """What a discrete parameter may be, in words: ``0 (LuGre), 1 (Stribeck) or 2
        (Karnopp)``, ``true or false``, ``an integer in [1, 8]``."""
        if self.type == "Enumeration":
            texts = [f"{value} ({name})" for name, value in self.items]
            return ", ".join(texts[:-1]) + " or " + texts[-1] if len(texts) > 1 else texts[0]
        if self.type == "Boolean":
            return "true or false"
        low = "-inf" if self.minimum is None else self.minimum
        high = "inf" if self.maximum is None else self.maximum
        return f"an integer in [{low}, {high}]"

    def value_of(self, value):
        """``value`` as this discrete parameter holds it (an Enumeration: an item's name or
        value, given as an int or a float of a whole number -> the item's value; an Integer: a
        whole number -> an int; a Boolean: true or false), or ValueError saying what is
        allowed."""
        if self.type == "Boolean":
            if isinstance(value, bool):
                return value
            raise ValueError(f"must be true or false, not {value!r}")
        if self.type == "Enumeration" and isinstance(value, str):
            names = dict(self.items)
            if value in names:
                return names[value]
            raise ValueError(f"must be one of {', '.join(names)} (or their values "
                             f"{self.allowed()}), not {value!r}")
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
                math.isfinite(value) and float(value).is_integer()):
            raise ValueError(f"must be {self.allowed()}, not {value!r}")
        number = int(value)
        if self.type == "Enumeration" and number not in dict(self.items).values():
            raise ValueError(f"must be {self.allowed()}, not {value!r}")
        if ((self.minimum is not None and number < self.minimum)
                or (self.maximum is not None and number > self.maximum)):
            raise ValueError(f"must be {self.allowed()}, not {value!r}")
        return number


@dataclass(frozen=True)
class Enumeration:
    """An ``[enumeration.NAME]`` type of the table: its items' (name, value) pairs in order."""

    name: str
    description: str
    items: tuple[tuple[str, int], ...]


@dataclass(frozen=True)
class Relation:
    """``left operator right`` that initialization demands; left and right are parameter names
    or numbers (strings as written in the table). ``start``: a relation of a start value, left
    to the FMU's initialization (see plant.toml)."""

    left: str
    operator: str
    right: str
    start: bool = False

    def holds(self, values: dict[str, float]) -> bool:
        return _COMPARE[self.operator](self.value(self.left, values), self.value(self.right, values))

    @staticmethod
    def value(operand: str, values: dict[str, float]) -> float:
        return float(values[operand]) if operand in values else float(operand)

    def message(self, values: dict[str, float]) -> str:
        """E.g. ``p_0 = 20000000.0 must exceed p_r = 30000000.0``."""
        right = f"{self.right} = {values[self.right]}" if self.right in values else self.right
        return f"{self.left} = {values[self.left]} {RELATION_PHRASES[self.operator]} {right}"


def derivative_unit(unit: str) -> str:
    """The unit of d/dt of a quantity in ``unit``: m -> m/s, m/s -> m/s2, Pa -> Pa/s."""
    if unit.endswith("/s"):
        return unit + "2"
    if unit.endswith("/s2"):
        return unit[:-1] + "3"
    return unit + "/s"


class ModelTable:
    """The table at ``path``; ``label`` names the model in messages ("plant parameter m = ...")."""

    def __init__(self, path: Path, label: str):
        self.path = Path(path)
        self.label = label
        self.checks = GENERIC_CHECKS

    def __repr__(self) -> str:
        return f"ModelTable({str(self.path)!r})"

    @cached_property
    def _table(self) -> dict:
        with open(self.path, "rb") as f:
            return tomllib.load(f)

    @cached_property
    def _model(self) -> dict:
        return self._table.get("model", {})

    # ---- what the FMU offers ([model]) -------------------------------------------------------

    @property
    def description(self) -> str:
        """The model description's description of the model."""
        return self._model["description"]

    @property
    def provides_model_exchange(self) -> bool:
        """Whether the FMU offers model exchange besides co-simulation (a model that samples
        its inputs once per communication step has no meaning without the steps)."""
        return bool(self._model.get("model_exchange", True))

    @property
    def default_experiment(self) -> dict[str, float]:
        """start_time, stop_time and step_size of the FMU's DefaultExperiment, s."""
        return {key: float(value) for key, value in self._model["default_experiment"].items()}

    @property
    def nominal_by_unit(self) -> dict[str, str]:
        """Unit -> the parameter whose default is the nominal of every variable in that unit."""
        return dict(self._model.get("nominal_by_unit", {}))

    # ---- variables -----------------------------------------------------------------------------

    @cached_property
    def variables(self) -> tuple[Variable, ...]:
        """All variables of the table in value-reference order: outputs, inputs, parameters."""
        table = self._table
        states = table.get("state", {})
        variables = []
        for name, entry in table.get("output", {}).items():
            variables.append(Variable(name, "output", entry["unit"], entry["description"],
                                      state=name in states))
        for name, entry in table.get("input", {}).items():
            variables.append(Variable(name, "input", entry["unit"], entry["description"],
                                      start=float(entry["start"])))
        for name, entry in table.get("parameter", {}).items():
            variables.append(self._parameter(name, entry))
        return tuple(variables)

    @cached_property
    def enumerations(self) -> dict[str, Enumeration]:
        """The ``[enumeration.NAME]`` types by NAME, in table order."""
        result = {}
        for type_name, entry in self._table.get("enumeration", {}).items():
            items = tuple(entry["items"].items())
            values = [value for _, value in items]
            if not items or any(isinstance(v, bool) or not isinstance(v, int)
                                or not -2**31 <= v < 2**31 for v in values) \
                    or len(set(values)) != len(values):
                raise ValueError(f"{self.path}: enumeration {type_name}: items must map names "
                                 "to distinct 32-bit integers")
            result[type_name] = Enumeration(type_name, entry["description"], items)
        return result

    def _parameter(self, name: str, entry: dict) -> Variable:
        kind = entry.get("type", "Real")
        common = dict(name=name, causality="parameter", description=entry["description"],
                      source=entry["source"])
        if kind == "Real":
            if entry["check"] not in self.checks:
                raise ValueError(f"{self.path}: parameter {name}: unknown check "
                                 f"{entry['check']!r}")
            return Variable(**common, unit=entry["unit"], start=float(entry["value"]),
                            check=entry["check"])
        if "unit" in entry or "check" in entry:
            raise ValueError(f"{self.path}: parameter {name}: a parameter of type {kind} has no "
                             "unit and no check (its type says what it may be)")
        common["unit"] = None
        if kind in self.enumerations:
            variable = Variable(**common, type="Enumeration", declared_type=kind,
                                items=self.enumerations[kind].items)
        elif kind in DISCRETE_TYPES:
            variable = Variable(**common, type=kind, minimum=entry.get("min"),
                                maximum=entry.get("max"))
        else:
            raise ValueError(f"{self.path}: parameter {name}: unknown type {kind!r} (Real, "
                             f"{', '.join(DISCRETE_TYPES)} or an enumeration of the table: "
                             f"{', '.join(self.enumerations) or 'none'})")
        try:
            start = variable.value_of(entry["value"])
        except ValueError as error:
            raise ValueError(f"{self.path}: parameter {name}: value {error}") from None
        return dataclasses.replace(variable, start=start)

    @cached_property
    def derivative_variables(self) -> tuple[Variable, ...]:
        """The FMU's variable ``der(x)`` (causality ``"local"``) of every state x, in state order;
        the FMU lists them after the table's variables."""
        return tuple(Variable(f"der({state.name})", "local", derivative_unit(state.unit),
                              f"Time derivative of the state {state.name}",
                              derivative_of=state.name)
                     for state in self.variables if state.state)

    @cached_property
    def event_indicators(self) -> tuple[tuple[str, str], ...]:
        """(name, description) of every event indicator, in table order."""
        return tuple((name, entry["description"])
                     for name, entry in self._table.get("event_indicator", {}).items())

    @cached_property
    def relations(self) -> tuple[Relation, ...]:
        """The relations between parameters of the [[relation]] list, in table order."""
        names = {v.name for v in self.variables if v.causality == "parameter"}
        result = []
        for entry in self._table.get("relation", []):
            left, operator_, right = entry["require"].split()
            if operator_ not in RELATION_PHRASES:
                raise ValueError(f"{self.path}: relation {entry['require']!r}: operator must be "
                                 f"one of {' '.join(RELATION_PHRASES)}")
            for operand in (left, right):
                if operand not in names:
                    try:
                        float(operand)
                    except ValueError:
                        raise ValueError(f"{self.path}: relation {entry['require']!r}: "
                                         f"{operand!r} is neither a parameter nor a number"
                                         ) from None
            if left not in names:
                raise ValueError(f"{self.path}: relation {entry['require']!r}: the left side "
                                 "must be a parameter")
            result.append(Relation(left, operator_, right, start=bool(entry.get("start", False))))
        return tuple(result)

    def default_parameters(self) -> dict[str, float]:
        """Default value of every parameter, by FMI name (SI units; a discrete parameter's as
        Variable.start)."""
        return {v.name: v.start for v in self.variables if v.causality == "parameter"}

    def output_names(self) -> tuple[str, ...]:
        """The outputs by FMI name, in value-reference order."""
        return tuple(v.name for v in self.variables if v.causality == "output")

    def input_names(self) -> tuple[str, ...]:
        return tuple(v.name for v in self.variables if v.causality == "input")

    def units(self) -> dict[str, str]:
        """Unit of every variable, by FMI name."""
        return {v.name: v.unit for v in self.variables}

    def parameter(self, name: str) -> Variable:
        """The parameter called ``name``; ValueError for an unknown one."""
        for variable in self.variables:
            if variable.causality == "parameter" and variable.name == name:
                return variable
        raise ValueError(f"unknown {self.label} parameter {name!r}")

    def parameter_value(self, name: str, value):
        """``value`` of the parameter ``name`` as the FMU and the model's Python side hold it:
        a discrete parameter's through Variable.value_of (an Enumeration's item name -> its
        value), a Real's as given; ValueError naming the parameter."""
        variable = self.parameter(name)
        if not variable.discrete:
            return value
        try:
            return variable.value_of(value)
        except ValueError as error:
            raise ValueError(f"{self.label} parameter {name} {error}") from None

    def check_parameters(self, values: dict[str, float]) -> None:
        """Raise ValueError naming the first parameter in ``values`` that is unknown, not finite
        or violates its check (a discrete one: is not one of its values, parameter_value); then
        the first relation that is not about a start value (those are the FMU's to check at
        initialization) and fails on the defaults updated by ``values``."""
        known = {v.name: v for v in self.variables if v.causality == "parameter"}
        for name, value in values.items():
            if name not in known:
                raise ValueError(f"unknown {self.label} parameter {name!r}")
            if known[name].discrete:
                self.parameter_value(name, value)
                continue
            check = known[name].check
            if not math.isfinite(value):
                raise ValueError(f"{self.label} parameter {name} = {value} is not finite")
            if check == "positive" and not value > 0:
                raise ValueError(f"{self.label} parameter {name} = {value} must be positive")
            if check == "non_negative" and not value >= 0:
                raise ValueError(f"{self.label} parameter {name} = {value} must not be negative")
        merged = self.default_parameters() | {
            name: self.parameter_value(name, value) for name, value in values.items()}
        for relation in self.relations:
            if not relation.start and not relation.holds(merged):
                raise ValueError(f"{self.label} parameters: {relation.message(merged)}")

    # ---- continuous states -----------------------------------------------------------------------

    @cached_property
    def _state_scale_expressions(self) -> tuple[tuple[str, ast.Expression, str], ...]:
        return tuple((name, ast.parse(entry["scale"], mode="eval"), entry["scale"])
                     for name, entry in self._table.get("state", {}).items())

    def _evaluate(self, node: ast.AST, values: dict[str, float], text: str) -> float:
        """Value of a parsed scale expression: parameter names, numbers, + - * / and unary
        minus."""
        if isinstance(node, ast.Expression):
            return self._evaluate(node.body, values, text)
        if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)):
            return float(node.value)
        if isinstance(node, ast.Name) and node.id in values:
            return values[node.id]
        if isinstance(node, ast.BinOp) and type(node.op) in _OPERATORS:
            return _OPERATORS[type(node.op)](self._evaluate(node.left, values, text),
                                             self._evaluate(node.right, values, text))
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
            return -self._evaluate(node.operand, values, text)
        raise ValueError(f"{self.path}: state scale {text!r}: only parameter names, numbers and "
                         f"+ - * / are allowed")

    def state_scale_expressions(self) -> dict[str, str]:
        """Each state's scale as written in the ``[state]`` table (checked to use only parameter
        names, numbers and + - * /), e.g. ``{"z": "(F_C + F_S) / sigma_0", ...}``; the FMU's C
        header gets them from here."""
        values = self.default_parameters()
        for _, tree, text in self._state_scale_expressions:
            self._evaluate(tree, values, text)
        return {name: text for name, _, text in self._state_scale_expressions}

    def state_names(self) -> tuple[str, ...]:
        """The integrator's states in the order of the state vector."""
        return tuple(name for name, _, _ in self._state_scale_expressions)

    def state_scales(self, parameters: dict[str, float] | None = None) -> dict[str, float]:
        """Nominal magnitude of each state (SI units) by name, from the ``[state]`` table
        evaluated on ``parameters`` (the defaults where a name is missing)."""
        values = self.default_parameters() | dict(parameters or {})
        return {name: self._evaluate(tree, values, text)
                for name, tree, text in self._state_scale_expressions}
