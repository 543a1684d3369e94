"""The FMI 3.0 FMU (model exchange and co-simulation) of a model the generic FMI layer hosts,
beside its FMI 2.0 one; the plant by default.

Built from the same model code and the same generic simulation (the model's folder and
``fmu_src/generic/``) with the FMI 3.0 layer ``fmi3Functions.c`` in place of ``fmi2Functions.c``;
its variables are those of the 2.0 FMU (the same names, value references, units, defaults, from
:mod:`hydrocyl.fmu.header`), its ModelStructure the same derived dependencies
(:mod:`hydrocyl.fmu.structure`), its instantiationToken the 2.0 FMU's GUID. What FMI 3.0 adds to
the description: the independent variable ``time`` and a local Float64 variable per event
indicator, whose value references fmi3Functions.c fixes (read from its source here, so that they
are stated once).

The plant's FMU is ``build/fmi3/HydraulicCylinderLuGre.fmu``: the file keeps the name of the
model (its modelIdentifier), as the Reference FMUs keep one file name per model in a folder per
FMI version, so that a tool that names results after the file gives both FMUs the same name. It
holds ``modelDescription.xml``, ``binaries/x86_64-linux/<identifier>.so``,
``binaries/x86_64-windows/<identifier>.dll`` where mingw-w64 is installed (as the 2.0 FMU's win64
binary, fmu/cross_compile.py) and ``sources/`` with ``buildDescription.xml`` (FMI 3.0's list of
the sources to compile).
"""
from __future__ import annotations

import re
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

from hydrocyl.errors import UserError
from hydrocyl.fmu import build
from hydrocyl.fmu.build import (FMI_HEADERS, PORTABLE_COMPILE_FLAGS, _compile, _cross_targets,
                                _scalar_variable, build_hash, is_up_to_date, model_attributes,
                                pack, stage)
from hydrocyl.fmu.cross_compile import cross_compile
from hydrocyl.fmu.header import fmu_variables, model_guid, value_references
from hydrocyl.fmu.model import FMI_LAYERS, PLANT_MODEL, FmuModel
from hydrocyl.fmu.structure import ModelStructure, derive_model_structure
from hydrocyl.models.table import ModelTable, Variable
from hydrocyl.paths import GENERIC_SOURCES, built_fmu

FMI_VERSION = 3
PLATFORM = "x86_64-linux"
# FMI 3.0's platform folder of each cross target of the 2.0 FMU (fmu/cross_compile.py)
CROSS_PLATFORMS = {"win64": "x86_64-windows"}
TIME_UNIT = "s"


def default_fmu3_path(model: FmuModel, sanitize: bool = False) -> Path:
    """Where ``hydrocyl build-fmu`` puts the model's FMI 3.0 FMU:
    ``build/fmi3/HydraulicCylinderLuGre.fmu`` for the plant (``build/sanitize/fmi3/`` its
    sanitizer build)."""
    return built_fmu(3, model.identifier, sanitize)


DEFAULT_FMU3 = default_fmu3_path(PLANT_MODEL)
DEFAULT_SANITIZE_FMU3 = default_fmu3_path(PLANT_MODEL, sanitize=True)
FMI3_LAYER_PATH = GENERIC_SOURCES / FMI_LAYERS[FMI_VERSION]


def _layer_constant(name: str) -> int:
    """An integer ``#define name N`` of fmi3Functions.c."""
    match = re.search(rf"^#define {name} (\d+)$", FMI3_LAYER_PATH.read_text(), re.MULTILINE)
    if match is None:
        raise UserError(f"{FMI3_LAYER_PATH}: no '#define {name} N'")
    return int(match.group(1))


def time_value_reference() -> int:
    """The value reference of the independent variable ``time`` (fmi3Functions.c's)."""
    return _layer_constant("TIME_VALUE_REFERENCE")


def event_indicator_value_references(table: ModelTable) -> dict[str, int]:
    """Name of the local variable of each event indicator -> its value reference: the first
    fmi3Functions.c fixes, then one by one in the table's order."""
    first = _layer_constant("FIRST_EVENT_INDICATOR_VALUE_REFERENCE")
    taken = set(value_references(table).values()) | {time_value_reference()}
    references = {f"indicator_{name}": first + i
                  for i, (name, _) in enumerate(table.event_indicators)}
    if taken & set(references.values()):
        raise UserError(f"{FMI3_LAYER_PATH}: FIRST_EVENT_INDICATOR_VALUE_REFERENCE = "
                        f"{first} collides with the table's value references (up to "
                        f"{max(taken)})")
    return references


# FMI 3.0's element of each type of the table's variables
FMI3_TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean",
              "Enumeration": "Enumeration"}


def _discrete(variable: Variable, value_reference: int) -> ET.Element:
    """A discrete parameter's Int32, Boolean or Enumeration element."""
    return ET.Element(FMI3_TYPES[variable.type], {
        "name": variable.name, "valueReference": str(value_reference),
        "description": variable.description, "causality": "parameter", "variability": "fixed",
        "initial": "exact"} | build.discrete_attributes(variable))


def type_definitions(table: ModelTable) -> ET.Element:
    """FMI 3.0's TypeDefinitions: an EnumerationType with its Items for every enumeration of the
    table."""
    element = ET.Element("TypeDefinitions")
    for enumeration in table.enumerations.values():
        definition = ET.SubElement(element, "EnumerationType", name=enumeration.name,
                                   description=enumeration.description)
        for name, value in enumeration.items:
            ET.SubElement(definition, "Item", name=name, value=str(value))
    return element


def _float64(variable: Variable, value_reference: int, table: ModelTable) -> ET.Element:
    """The variable's Float64 element: the attributes of its FMI 2.0 ScalarVariable and of the
    Real inside it in one element (the 2.0 generator is the one place that decides them); the
    derivative attribute names the state by value reference (2.0: by index, the same number).
    The inputs are intermediate variables: co-simulation asks the importer for them inside a step
    (FMI 3.0's replacement of 2.0's input derivatives)."""
    scalar = _scalar_variable(variable, value_reference, table)
    element = ET.Element("Float64", dict(scalar.attrib) | dict(scalar.find("Real").attrib))
    if variable.causality == "input":
        element.set("intermediateUpdate", "true")
    if variable.derivative_of:
        element.set("derivative", str(value_references(table)[variable.derivative_of]))
    return element


def model_structure_element(derived: ModelStructure, table: ModelTable) -> ET.Element:
    """FMI 3.0's ModelStructure: the same derived dependencies as the 2.0 FMU's (Outputs and
    state derivatives on states and inputs, initial unknowns on inputs and parameters), by value
    reference; then the event indicators (on everything: no derived dependencies)."""
    refs = value_references(table)

    def unknown(kind: str, name: str, dependencies: tuple[str, ...]) -> None:
        ET.SubElement(element, kind, valueReference=str(refs[name]), dependencies=" ".join(
            str(r) for r in sorted(refs[d] for d in dependencies)))

    element = ET.Element("ModelStructure")
    variables = fmu_variables(table)
    for v in variables:
        if v.causality == "output":
            unknown("Output", v.name, derived.on_states_and_inputs(derived.outputs[v.name]))
    for v in variables:
        if v.derivative_of:
            unknown("ContinuousStateDerivative", v.name,
                    derived.on_states_and_inputs(derived.derivatives[v.derivative_of]))
    for v in variables:
        if v.causality == "output":
            unknown("InitialUnknown", v.name, derived.initial(v.name))
        elif v.derivative_of:
            unknown("InitialUnknown", v.name, derived.initial_derivative(v.derivative_of))
    for value_reference in event_indicator_value_references(table).values():
        ET.SubElement(element, "EventIndicator", valueReference=str(value_reference))
    return element


def _capabilities(model: FmuModel) -> dict[str, str]:
    return {"modelIdentifier": model.identifier, "needsExecutionTool": "false",
            "canBeInstantiatedOnlyOncePerProcess": "false", "canGetAndSetFMUState": "true",
            "canSerializeFMUState": "true", "providesDirectionalDerivatives": "false",
            "providesAdjointDerivatives": "false", "providesPerElementDependencies": "false"}


def generate_model_description(model: FmuModel, guid: str, derived: ModelStructure) -> str:
    """modelDescription.xml of the model's FMI 3.0 FMU: co-simulation, and model exchange where
    the model offers it."""
    table = model.table
    variables = fmu_variables(table)
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "3.0",
        "modelName": model.identifier,
        "instantiationToken": guid,
        **model_attributes(table),
    })
    if table.provides_model_exchange:
        ET.SubElement(root, "ModelExchange", _capabilities(model)
                      | {"needsCompletedIntegratorStep": "true"})  # the model's observer runs there
    ET.SubElement(root, "CoSimulation", _capabilities(model) | {
        "canHandleVariableCommunicationStepSize": "true",
        "maxOutputDerivativeOrder": "0",
        "hasEventMode": "false",
        "providesIntermediateUpdate": "true",
        "canReturnEarlyAfterIntermediateUpdate": "false",
    })
    build.append_common_elements(root, {v.unit for v in variables} | {TIME_UNIT}, table,
                                 type_definitions(table))

    model_variables = ET.SubElement(root, "ModelVariables")
    ET.SubElement(model_variables, "Float64", name="time",
                  valueReference=str(time_value_reference()), causality="independent",
                  variability="continuous", description="Simulation time", unit=TIME_UNIT)
    refs = value_references(table)
    for variable in variables:
        model_variables.append(_discrete(variable, refs[variable.name]) if variable.discrete
                               else _float64(variable, refs[variable.name], table))
    for (name, description), (variable, value_reference) in zip(
            table.event_indicators, event_indicator_value_references(table).items()):
        ET.SubElement(model_variables, "Float64", name=variable,
                      valueReference=str(value_reference),
                      description=f"Event indicator {name}: {description}",
                      causality="local", variability="continuous", initial="calculated")
    root.append(model_structure_element(derived, table))
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def generate_build_description(model: FmuModel) -> str:
    """sources/buildDescription.xml: the C files ``fmpy compile`` (or any importer) builds."""
    root = ET.Element("fmiBuildDescription", fmiVersion="3.0")
    configuration = ET.SubElement(root, "BuildConfiguration", modelIdentifier=model.identifier)
    file_set = ET.SubElement(configuration, "SourceFileSet", language="C99")
    for name in model.source_files(FMI_VERSION):
        ET.SubElement(file_set, "SourceFile", name=name)
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def build_fmu3(out: Path | None = None, sanitize: bool = False, force: bool = False,
               model: FmuModel = PLANT_MODEL) -> bool:
    """Build the model's FMI 3.0 FMU into ``out`` (default: default_fmu3_path); return False
    when it was up to date."""
    out = default_fmu3_path(model, sanitize) if out is None else out
    source_files = model.source_files(FMI_VERSION)
    cross_targets = _cross_targets(sanitize)
    stamp = build_hash(model, FMI_VERSION, sanitize, cross_targets,
                       extra_inputs=(Path(__file__),)).encode()
    if not force and is_up_to_date(out, stamp):
        return False
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        sources, binaries = stage(model, root, source_files, PLATFORM)
        (sources / "buildDescription.xml").write_text(generate_build_description(model))
        structure = derive_model_structure(model, sources)
        (root / "modelDescription.xml").write_text(
            generate_model_description(model, model_guid(model.table), structure))
        _compile(sources, binaries / f"{model.identifier}.so", sanitize, source_files)
        for target in cross_targets:
            target_dir = root / "binaries" / CROSS_PLATFORMS[target.platform]
            target_dir.mkdir()
            cross_compile(target, [sources / name for name in source_files],
                          [sources, FMI_HEADERS], target_dir / f"{model.identifier}{target.suffix}",
                          PORTABLE_COMPILE_FLAGS)
        pack(root, out, stamp)
    return True
