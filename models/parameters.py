"""The plant's variable table (``plant.toml``), the single source of every default.

The FMU's C header and modelDescription.xml are generated from this table at build time, the
Python reference plant and the controller's rough model take their defaults from it, so no
second copy of a default exists anywhere. The table is read as every model's is
(:mod:`hydrocyl.models.table`); this module is the plant's view of it.
"""
from __future__ import annotations

from pathlib import Path

from hydrocyl.models.table import ModelTable, Relation, Variable

PLANT_TABLE = Path(__file__).with_name("plant.toml")

PLANT = ModelTable(PLANT_TABLE, "plant")

# The values of the Enumeration parameters friction_model (fmu_src/HydraulicCylinderLuGre/model.h
# FrictionModel, docs/friction.md) and solver (fmu_src/generic/solver.h SolverMethod,
# docs/stiff-solver.md), from the table's enumerations: value -> item name.
FRICTION_MODELS = {value: name for name, value in PLANT.enumerations["FrictionModel"].items}
SOLVERS = {value: name for name, value in PLANT.enumerations["SolverMethod"].items}


def plant_variables() -> tuple[Variable, ...]:
    """All plant variables of the table in value-reference order: outputs, inputs, parameters."""
    return PLANT.variables


def derivative_variables() -> tuple[Variable, ...]:
    """The FMU's variable ``der(x)`` of every state x, in state order."""
    return PLANT.derivative_variables


def event_indicators() -> tuple[tuple[str, str], ...]:
    """(name, description) of every event indicator of plant.toml, in table order."""
    return PLANT.event_indicators


def relations() -> tuple[Relation, ...]:
    """The relations between parameters of plant.toml's [[relation]] list, in table order."""
    return PLANT.relations


def default_parameters() -> dict[str, float]:
    """Default value of every plant parameter, by FMI name (SI units)."""
    return PLANT.default_parameters()


def output_names() -> tuple[str, ...]:
    """The plant's outputs by FMI name, in value-reference order (the order of every table of
    outputs: the FMU's, the reference plant's, the recorded runs')."""
    return PLANT.output_names()


def input_names() -> tuple[str, ...]:
    return PLANT.input_names()


def units() -> dict[str, str]:
    """Unit of every plant variable, by FMI name."""
    return PLANT.units()


def check_parameters(values: dict[str, float]) -> None:
    """Raise ValueError naming the first parameter that violates its check, or an unknown name.

    Also demands the relations of plant.toml that are not about a start value (p_0 > p_r), and
    that the Rosenbrock solver is not asked to locate Karnopp's state events.
    """
    PLANT.check_parameters(values)
    merged = default_parameters() | {name: parameter_value(name, value)
                                     for name, value in values.items()}
    if SOLVERS[merged["solver"]] == "Rosenbrock" and FRICTION_MODELS[merged["friction_model"]] \
            == "Karnopp":
        raise ValueError("plant parameter solver = 1 (Rosenbrock) does not locate the state "
                         "events of friction_model = 2 (Karnopp): use solver = 0 "
                         "(Dormand-Prince)")


def parameter_value(name: str, value):
    """The value of the plant parameter ``name`` as the FMU holds it: an Enumeration's item name
    (``"Karnopp"``) or value (``2``, ``2.0``) -> the value (2); a Real's as given
    (ModelTable.parameter_value)."""
    return PLANT.parameter_value(name, value)


def state_scale_expressions() -> dict[str, str]:
    """Each state's scale as written in ``plant.toml``'s ``[state]`` table, e.g.
    ``{"z": "(F_C + F_S) / sigma_0", ...}``."""
    return PLANT.state_scale_expressions()


def state_names() -> tuple[str, ...]:
    """The integrator's states in the order of the state vector: y, v, p_A, p_B, z."""
    return PLANT.state_names()


def state_scales(parameters: dict[str, float] | None = None) -> dict[str, float]:
    """Nominal magnitude of each state (SI units) by name, from ``plant.toml``'s ``[state]``
    table evaluated on ``parameters`` (the defaults where a name is missing): y: H, v: 1 m/s,
    p_A and p_B: p_0, z: the bristle deflection at breakaway (F_C + F_S)/sigma_0. Solvers take
    their absolute tolerance relative to it; the validation divides the states' errors by it."""
    return PLANT.state_scales(parameters)
