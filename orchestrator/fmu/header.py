"""``model_variables.h``: a model's variable table for the C code, generated from its table
(``models/plant.toml`` for the plant) and committed in the model's folder
(``fmu_src/HydraulicCylinderLuGre/``), so that ``fmu_src/`` compiles on its own
(``make -C fmu_src``).

It holds X-macro lists of the outputs, inputs, parameters (with their defaults and checks), the
continuous states (the outputs the ``[state]`` table names, in table order) and their count, the
event indicators and their count, the relations between parameters, the interfaces offered, the
log categories, and the GUID. The GUID is a hash of everything else in the header: it changes
exactly when the interface the C code is compiled against changes (names, value references,
defaults, states, checks), so a committed header stays current through edits of the C sources.
``hydrocyl build-fmu --write-header`` rewrites the committed copy;
``tests/fmu/test_fmu_sources.py`` fails while the plant's is not current.
"""
from __future__ import annotations

import hashlib
import re
import uuid

from hydrocyl.errors import UserError
from hydrocyl.fmu.model import GENERATED_HEADER, FmuModel
from hydrocyl.models.table import RELATION_PHRASES, ModelTable, Variable
from hydrocyl.paths import RESOURCE_ROOT

# The log categories of FMI 2.0's standard set, declared in the model description; the C code's
# category enumeration is generated from this list too.
LOG_CATEGORIES = (
    ("logEvents", "Initialization, termination and integrator statistics"),
    ("logStatusWarning", "Warnings: conditions the model's equations do not cover"),
    ("logStatusDiscard", "Steps the embedded solver could not complete (fmi2Discard)"),
    ("logStatusError", "Errors: bad arguments, non-physical parameters, illegal call sequence"),
    ("logStatusFatal", "Fatal errors"),
    ("logStatusPending", "Asynchronous steps (never used: doStep is synchronous)"),
    ("logAll", "All of the above"),
)


def fmu_variables(table: ModelTable) -> tuple[Variable, ...]:
    """Every variable of the model's FMU: the table's, then the derivative of every state."""
    return table.variables + table.derivative_variables


def value_references(table: ModelTable) -> dict[str, int]:
    """Value reference of every FMU variable: in fmu_variables' order starting at 1."""
    return {v.name: i for i, v in enumerate(fmu_variables(table), start=1)}


def c_double(value: float) -> str:
    """The C literal of a double that reads back to the same value."""
    # repr() is the shortest string that reads back to the same double, in C as in Python.
    text = repr(float(value))
    if text in ("inf", "-inf", "nan"):
        raise UserError(f"default {text} is not a finite number")
    return text


def _relation_operand(operand: str, parameters: set[str]) -> tuple[str, str, str]:
    """(text in the message, C expression, 1 when it is a parameter else 0)"""
    if operand in parameters:
        return operand, f"v->{operand}", "1"
    return operand, c_double(float(operand)), "0"


# The parameters of the embedded solver, which every model with continuous states has
# (fmu_src/generic/cosimulation.h), with their types: the method is an Enumeration whose values
# are those of fmu_src/generic/solver.h's SolverMethod.
SOLVER_PARAMETERS = {"rtol": "Real", "atol": "Real", "solver": "Enumeration"}
SOLVER_METHOD_VALUES = (0, 1)


def _check_solver_parameters(table: ModelTable) -> None:
    if not table.derivative_variables:
        return
    parameters = {v.name: v for v in table.variables if v.causality == "parameter"}
    missing = [name for name in SOLVER_PARAMETERS if name not in parameters]
    if missing:
        raise UserError(f"{table.path}: a model with continuous states has the embedded solver's "
                        f"parameters {', '.join(SOLVER_PARAMETERS)}; missing: {', '.join(missing)}")
    for name, kind in SOLVER_PARAMETERS.items():
        if parameters[name].type != kind:
            raise UserError(f"{table.path}: the embedded solver's parameter {name} must be of "
                            f"type {kind}, not {parameters[name].type}")
    values = tuple(value for _, value in parameters["solver"].items)
    if values != SOLVER_METHOD_VALUES:
        raise UserError(f"{table.path}: the items of the parameter solver must have the values "
                        f"{SOLVER_METHOD_VALUES} (Dormand-Prince, Rosenbrock), not {values}")


def _allowed_expression(variable: Variable) -> str:
    """C on an int x: whether x is a value the discrete parameter may take."""
    if variable.type == "Enumeration":
        return " || ".join(f"(x) == {value}" for _, value in variable.items)
    if variable.type == "Boolean":
        return "(x) == 0 || (x) == 1"
    bounds = [f"(x) >= {variable.minimum}" if variable.minimum is not None else "",
              f"(x) <= {variable.maximum}" if variable.maximum is not None else ""]
    return " && ".join(b for b in bounds if b) or "(void)(x), 1"


def _probe_values(variable: Variable) -> tuple[int, ...]:
    """The values of a discrete parameter the dependency probe visits: every item, both
    Booleans, an Integer's default and its neighbours within its bounds."""
    if variable.type == "Enumeration":
        return tuple(value for _, value in variable.items)
    if variable.type == "Boolean":
        return (0, 1)
    return tuple(value for value in (variable.start - 1, variable.start, variable.start + 1)
                 if (variable.minimum is None or value >= variable.minimum)
                 and (variable.maximum is None or value <= variable.maximum))


def _body(table: ModelTable) -> list[str]:
    _check_solver_parameters(table)
    refs = value_references(table)
    variables = table.variables
    parameters = {v.name for v in variables if v.causality == "parameter"}
    states = [v for v in variables if v.state]
    lines = ["/* X(name, value_reference) */", "#define MODEL_OUTPUTS(X) \\"]
    lines += [f"    X({v.name}, {refs[v.name]}) \\" for v in variables if v.causality == "output"]
    lines += ["", "/* X(name, value_reference, start) */", "#define MODEL_INPUTS(X) \\"]
    lines += [f"    X({v.name}, {refs[v.name]}, {c_double(v.start)}) \\"
              for v in variables if v.causality == "input"]
    real = [v for v in variables if v.causality == "parameter" and not v.discrete]
    discrete = [v for v in variables if v.causality == "parameter" and v.discrete]
    lines += ["", "/* The Real parameters: X(name, value_reference, default, check), check one of",
              "   " + ", ".join(f"CHECK_{check}" for check in table.checks) + " */",
              "#define MODEL_PARAMETERS(X) \\"]
    lines += [f"    X({v.name}, {refs[v.name]}, {c_double(v.start)}, CHECK_{v.check}) \\"
              for v in real]
    lines += ["", "/* The Integer, Boolean and Enumeration parameters, ints in ModelVariables (an",
              "   Enumeration holds its item's value, a Boolean 0 or 1): X(name, value_reference,",
              "   default, type), type one of TYPE_INTEGER, TYPE_BOOLEAN, TYPE_ENUMERATION */",
              "#define MODEL_DISCRETE_PARAMETERS(X) \\"]
    lines += [f"    X({v.name}, {refs[v.name]}, {int(v.start)}, TYPE_{v.type.upper()}) \\"
              for v in discrete]
    if discrete:
        lines += ["", "/* The values each of them may take: ALLOWED_<name>(x), and in words; the values",
                  "   the dependency probe (dependencies.c) visits */"]
    for v in discrete:
        lines += [f"#define ALLOWED_{v.name}(x) ({_allowed_expression(v)})",
                  f'#define ALLOWED_{v.name}_TEXT "{v.allowed()}"',
                  f"#define PROBE_VALUES_{v.name} {{ {', '.join(map(str, _probe_values(v)))} }}"]
    lines += ["", "/* Everything the equations read besides the state and the model's memory: the",
              "   parameters and the inputs */", "typedef struct {"]
    lines += [f"    double {v.name};" for v in real]
    lines += [f"    int {v.name};" for v in discrete]
    lines += [f"    double {v.name};" for v in variables if v.causality == "input"]
    lines += ["} ModelVariables;"]
    lines += ["", "/* The continuous states in the order of the state vector (the outputs the",
              "   [state] table names): X(index, output name, value reference, unit,",
              "   value reference of its derivative der(name)) */",
              "#define MODEL_STATES(X) \\"]
    lines += [f'    X(STATE_{v.name.upper()}, {v.name}, {refs[v.name]}, "{v.unit}", '
              f'{refs[f"der({v.name})"]}) \\' for v in states]
    lines += ["", f"#define N_STATES {len(states)}"]
    if states:
        lines += ["enum { " + ", ".join(f"STATE_{v.name.upper()}" for v in states) + " };"]
    lines += ["", "/* Each state's nominal magnitude, as C on `const ModelVariables *v` (the [state]",
              "   table): X(index, scale) */", "#define MODEL_STATE_SCALES(X) \\"]
    for name, text in table.state_scale_expressions().items():
        expression = re.sub(r"[A-Za-z_][A-Za-z0-9_]*",
                            lambda m: f"v->{m.group(0)}" if m.group(0) in parameters else m.group(0),
                            text)
        lines.append(f"    X(STATE_{name.upper()}, ({expression})) \\")
    indicators = table.event_indicators
    lines += ["", "/* The event indicators (model exchange) in order, see the table */",
              f"#define N_EVENT_INDICATORS {len(indicators)}"]
    if indicators:
        lines += ["enum { " + ", ".join(f"EVENT_{name.upper()}" for name, _ in indicators) + " };"]
    lines += ["", "/* Relations initialization demands, as C on `const ModelVariables *v`:",
              "   X(left name, left, operator, right text, right, right is a parameter, phrase) */",
              "#define MODEL_RELATIONS(X) \\"]
    for relation in table.relations:
        left = _relation_operand(relation.left, parameters)
        right = _relation_operand(relation.right, parameters)
        lines.append(f'    X("{left[0]}", {left[1]}, {relation.operator}, "{right[0]}", {right[1]}, '
                     f'{right[2]}, "{RELATION_PHRASES[relation.operator]}") \\')
    lines += ["", "/* 1 when the FMU offers model exchange besides co-simulation */",
              f"#define MODEL_PROVIDES_MODEL_EXCHANGE {int(table.provides_model_exchange)}"]
    lines += ["", "/* X(name) */", "#define LOG_CATEGORIES(X) \\"]
    lines += [f"    X({name}) \\" for name, _ in LOG_CATEGORIES]
    return lines


def model_guid(table: ModelTable) -> str:
    """The model's GUID: a hash of the header's table (see the module's docstring)."""
    digest = hashlib.sha256("\n".join(_body(table)).encode()).digest()
    return "{" + str(uuid.UUID(bytes=digest[:16])) + "}"


def _shown(table: ModelTable) -> str:
    """The table's path as the header names it: from the project's root where it is inside."""
    path = table.path.resolve()
    return str(path.relative_to(RESOURCE_ROOT)) if path.is_relative_to(RESOURCE_ROOT) else path.name


def generate_header(table: ModelTable) -> str:
    """The text of the model's ``model_variables.h``."""
    lines = [
        f"/* Generated by `hydrocyl build-fmu --write-header` from {_shown(table)}: do not edit. */",
        "#ifndef MODEL_VARIABLES_H",
        "#define MODEL_VARIABLES_H",
        "",
        "/* hash of the table below: changes with the interface */",
        f'#define MODEL_GUID "{model_guid(table)}"',
        "",
        *_body(table),
        "",
        "#endif",
        "",
    ]
    return "\n".join(lines)


def header_is_current(model: FmuModel) -> bool:
    """Whether the model's committed header is what its table gives."""
    header = model.committed_header
    return header.is_file() and header.read_text() == generate_header(model.table)
