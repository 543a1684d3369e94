"""``hydrocyl build-fmu``: the FMI 2.0 FMU (model exchange and co-simulation) of a model the
generic FMI layer hosts (model.py); the plant ``HydraulicCylinderLuGre`` by default.

Everything the C code and the model description know about the model's variables (names, value
references, units, defaults, checks, states, relations) is generated from its table
(``models/plant.toml`` for the plant), the one table of its defaults: ``model_variables.h``
(header.py; committed in the model's folder so that the C sources build on their own, and
shipped in ``sources/``) and ``modelDescription.xml``, whose ModelStructure is derived from the
equations (structure.py). The C sources hold no default of their own.

The FMU ``<identifier>.fmu`` holds ``modelDescription.xml``, ``binaries/linux64/<identifier>.so``,
``binaries/win64/<identifier>.dll`` when mingw-w64 is installed (``cross_compile.py``) and
``sources/`` (the model's and the generic layer's ``.c`` and ``.h`` files in one flat folder, so
``fmpy compile`` can rebuild the binary on another platform with the listed sources and no extra
defines). The FMI headers come from the installed fmpy package, never from a copy in the
repository.
"""
from __future__ import annotations

import hashlib
import shutil
import subprocess
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import fmpy

from hydrocyl import __version__
from hydrocyl.errors import UserError
from hydrocyl.fmu import cross_compile as cross_compile_module
from hydrocyl.fmu import header, structure, units
from hydrocyl.fmu import model as model_module
from hydrocyl.fmu.cross_compile import available_targets, cross_compile
from hydrocyl.fmu.header import (GENERATED_HEADER, LOG_CATEGORIES, c_double, fmu_variables,
                                 generate_header, model_guid, value_references)
from hydrocyl.fmu.model import PLANT_MODEL, PROBE_SOURCE, FmuModel
from hydrocyl.fmu.structure import ModelStructure, derive_model_structure, model_structure_element
from hydrocyl.fmu.units import DISPLAY_UNITS, unit_element
from hydrocyl.models import table as table_module
from hydrocyl.models.table import ModelTable, Variable
from hydrocyl.paths import built_fmu

FMI_HEADERS = Path(fmpy.__file__).parent / "c-code"
FMI_VERSION = 2
PLATFORM = "linux64"

# -fno-math-errno: no code reads errno, so sqrt is the processor's instruction (the same correctly
# rounded result) rather than a call; nothing that changes rounding (no -ffast-math, no -march).
COMPILE_FLAGS = ("-std=c99", "-shared", "-fPIC", "-O2", "-fno-math-errno", "-Wall", "-Wextra",
                 "-Wpedantic", "-Werror", "-fvisibility=hidden")
LINK_FLAGS = ("-Wl,-z,defs", "-static-libgcc", "-lm")
# The cross targets take the same flags less the ELF-only ones: a DLL exports what fmi2Functions.h
# marks __declspec(dllexport), and all Windows code is position independent.
PORTABLE_COMPILE_FLAGS = tuple(f for f in COMPILE_FLAGS
                               if f not in ("-fPIC", "-fvisibility=hidden"))
SANITIZE_FLAGS = ("-fsanitize=address,undefined", "-fno-omit-frame-pointer", "-g")

# The DefaultExperiment's tolerance is the default of the solver's parameter rtol (a model with
# continuous states has it): an importer that passes it to fmi2SetupExperiment (fmpy does) runs
# the embedded solver exactly as the FMU's own default.
DEFAULT_TOLERANCE_PARAMETER = "rtol"

# min from each parameter's check in its table. FMI's min is inclusive (value >= min), so a
# "positive" parameter gets min = 0 too: an importer keeps its values at or above 0 and the FMU
# rejects exactly 0 at initialization.
MINIMUM_BY_CHECK = {"positive": 0.0, "non_negative": 0.0}


def default_fmu_path(model: FmuModel, sanitize: bool = False) -> Path:
    """Where ``hydrocyl build-fmu`` puts the model's FMI 2.0 FMU (its sanitizer build under
    ``sanitize/``): ``build/HydraulicCylinderLuGre.fmu`` for the plant."""
    return built_fmu(2, model.identifier, sanitize)


DEFAULT_SANITIZE_FMU = default_fmu_path(PLANT_MODEL, sanitize=True)


def discrete_attributes(variable: Variable) -> dict[str, str]:
    """The attributes of a discrete parameter's type element (FMI 2.0's Integer, Boolean or
    Enumeration inside its ScalarVariable, FMI 3.0's Int32, Boolean or Enumeration): its start
    (an Enumeration's: its item's value), an Integer's bounds, an Enumeration's declared type."""
    attributes = {"start": str(variable.start).lower() if variable.type == "Boolean"
                  else str(variable.start)}
    if variable.declared_type:
        attributes = {"declaredType": variable.declared_type} | attributes
    if variable.minimum is not None:
        attributes["min"] = str(variable.minimum)
    if variable.maximum is not None:
        attributes["max"] = str(variable.maximum)
    return attributes


def _scalar_variable(variable: Variable, value_reference: int, table: ModelTable) -> ET.Element:
    element = ET.Element("ScalarVariable", name=variable.name,
                         valueReference=str(value_reference), description=variable.description,
                         causality=variable.causality)
    if variable.discrete:  # (a parameter)
        element.set("variability", "fixed")
        element.set("initial", "exact")
        ET.SubElement(element, variable.type, discrete_attributes(variable))
        return element
    real = {"unit": variable.unit}
    if variable.unit in DISPLAY_UNITS:
        real["displayUnit"] = DISPLAY_UNITS[variable.unit][0]
    if variable.unit in table.nominal_by_unit:
        real["nominal"] = c_double(table.default_parameters()[table.nominal_by_unit[variable.unit]])
    if variable.check in MINIMUM_BY_CHECK:
        real["min"] = c_double(MINIMUM_BY_CHECK[variable.check])
    if variable.causality == "parameter":
        element.set("variability", "fixed")
        element.set("initial", "exact")
        real["start"] = c_double(variable.start)
    elif variable.causality == "input":
        element.set("variability", "continuous")
        real["start"] = c_double(variable.start)
    else:
        element.set("variability", "continuous")
        element.set("initial", "calculated")
    if variable.derivative_of:
        real["derivative"] = str(value_references(table)[variable.derivative_of])  # (= its index)
    ET.SubElement(element, "Real", real)
    return element


def model_attributes(table: ModelTable) -> dict[str, str]:
    """The model description's attributes that say what the model is, the same in every FMI
    version."""
    return {
        "description": table.description,
        "author": "hydrocyl project",
        "version": __version__,
        "license": "BSD-2-Clause",
        "generationTool": f"hydrocyl build-fmu {__version__}",
        "variableNamingConvention": "flat",
    }


def default_experiment(table: ModelTable) -> dict[str, str]:
    """The DefaultExperiment's attributes: the table's times and, for a model with the embedded
    solver, its default tolerance."""
    times = table.default_experiment
    attributes = {"startTime": f"{times['start_time']:g}", "stopTime": f"{times['stop_time']:g}",
                  "stepSize": f"{times['step_size']:g}"}
    if table.derivative_variables:
        attributes["tolerance"] = c_double(table.default_parameters()[DEFAULT_TOLERANCE_PARAMETER])
    return attributes


def append_common_elements(root: ET.Element, units: set[str], table: ModelTable,
                           type_definitions: ET.Element | None = None) -> None:
    """The UnitDefinitions, the version's TypeDefinitions (where the model has enumerations),
    LogCategories and DefaultExperiment of a model description (FMI 2.0 and 3.0 alike)
    appended to ``root``; ``units`` are those of the Real variables (a discrete one has none)."""
    unit_definitions = ET.SubElement(root, "UnitDefinitions")
    for unit in sorted(unit for unit in units if unit):
        try:
            unit_definitions.append(unit_element(unit))
        except UserError as error:
            raise UserError(f"{table.path}: {error}") from None
    if type_definitions is not None and len(type_definitions):
        root.append(type_definitions)
    log_categories = ET.SubElement(root, "LogCategories")
    for name, description in LOG_CATEGORIES:
        ET.SubElement(log_categories, "Category", name=name, description=description)
    ET.SubElement(root, "DefaultExperiment", default_experiment(table))


def type_definitions(table: ModelTable) -> ET.Element:
    """FMI 2.0's TypeDefinitions: a SimpleType with an Enumeration of its Items for every
    enumeration of the table (FMI tools show a drop-down list of the items)."""
    element = ET.Element("TypeDefinitions")
    for enumeration in table.enumerations.values():
        simple_type = ET.SubElement(element, "SimpleType", name=enumeration.name,
                                    description=enumeration.description)
        items = ET.SubElement(simple_type, "Enumeration")
        for name, value in enumeration.items:
            ET.SubElement(items, "Item", name=name, value=str(value))
    return element


def generate_model_description(model: FmuModel, guid: str, derived: ModelStructure) -> str:
    """modelDescription.xml of the model's FMI 2.0 FMU: co-simulation, and model exchange where
    the model offers it."""
    table = model.table
    variables = fmu_variables(table)

    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "2.0",
        "modelName": model.identifier,
        "guid": guid,
        **model_attributes(table),
        "numberOfEventIndicators": str(len(table.event_indicators)),
    })
    interfaces = []
    if table.provides_model_exchange:
        interfaces.append(ET.SubElement(root, "ModelExchange", {
            "modelIdentifier": model.identifier,
            "needsExecutionTool": "false",
            "completedIntegratorStepNotNeeded": "false",  # the model's observer runs there
            "canBeInstantiatedOnlyOncePerProcess": "false",
            "canNotUseMemoryManagementFunctions": "false",
            "canGetAndSetFMUstate": "true",
            "canSerializeFMUstate": "true",
            "providesDirectionalDerivative": "false",
        }))
    interfaces.append(ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": model.identifier,
        "needsExecutionTool": "false",
        "canHandleVariableCommunicationStepSize": "true",
        "canInterpolateInputs": "true",  # fmi2SetRealInputDerivatives, first order
        "maxOutputDerivativeOrder": "0",
        "canRunAsynchronuously": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false",
        "canNotUseMemoryManagementFunctions": "false",
        "canGetAndSetFMUstate": "true",
        "canSerializeFMUstate": "true",
        "providesDirectionalDerivative": "false",
    }))
    for interface in interfaces:
        source_files = ET.SubElement(interface, "SourceFiles")
        for name in model.source_files(FMI_VERSION):
            ET.SubElement(source_files, "File", name=name)

    append_common_elements(root, {v.unit for v in variables}, table, type_definitions(table))

    model_variables = ET.SubElement(root, "ModelVariables")
    refs = value_references(table)
    for variable in variables:
        model_variables.append(_scalar_variable(variable, refs[variable.name], table))

    root.append(model_structure_element(derived, table))

    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def _build_inputs(model: FmuModel, fmi_version: int) -> list[Path]:
    generator = [Path(module.__file__) for module in (
        table_module, model_module, header, structure, units, cross_compile_module)] + [Path(__file__)]
    sources = model.source_files(fmi_version) + model.header_files()
    return ([model.table.path, model.generic / PROBE_SOURCE] + generator
            + [model.path_of(name) for name in sources])


def build_hash(model: FmuModel, fmi_version: int, sanitize: bool, cross_targets=(),
               extra_inputs: tuple[Path, ...] = ()) -> str:
    """Hash of everything the model's FMU of ``fmi_version`` is made from (table, sources, this
    generator, build flags and the cross targets it holds binaries for; ``extra_inputs``: the
    files that FMI version's generator adds)."""
    digest = hashlib.sha256()
    for path in _build_inputs(model, fmi_version) + list(extra_inputs):
        if not path.is_file():
            raise UserError(f"FMU source {path} is missing")
        digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    digest.update(" ".join(COMPILE_FLAGS + LINK_FLAGS).encode())
    if sanitize:
        digest.update(" ".join(SANITIZE_FLAGS).encode())
    for target in cross_targets:  # (their flags are in cross_compile.py, one of the inputs)
        digest.update(target.platform.encode() + b"\0")
    return digest.hexdigest()


def _cross_targets(sanitize: bool):
    # The sanitizer runtimes are linux64's: a sanitizer build has no cross binaries.
    return () if sanitize else available_targets()


def _compile(sources_dir: Path, binary: Path, sanitize: bool,
             source_files: tuple[str, ...]) -> None:
    compiler = shutil.which("gcc")
    if compiler is None:
        raise UserError("gcc not found: the FMUs are built with gcc (install it, e.g. "
                        "apt-get install gcc)")
    command = [compiler, *COMPILE_FLAGS]
    if sanitize:
        command += SANITIZE_FLAGS
    command += [f"-I{sources_dir}", f"-I{FMI_HEADERS}"]
    command += [str(sources_dir / name) for name in source_files]
    command += ["-o", str(binary), *LINK_FLAGS]
    result = subprocess.run(command, capture_output=True, text=True)
    if result.returncode != 0 or result.stderr.strip():
        raise UserError(f"compiling the FMU {binary.name} failed (warnings count as errors):\n"
                        + " ".join(command) + "\n" + result.stderr)


def build_fmu(out: Path | None = None, sanitize: bool = False, force: bool = False,
              model: FmuModel = PLANT_MODEL) -> bool:
    """Build the model's FMI 2.0 FMU into ``out`` (default: default_fmu_path); return False when
    it was up to date (nothing rebuilt)."""
    out = default_fmu_path(model, sanitize) if out is None else out
    source_files = model.source_files(FMI_VERSION)
    # the stamp holds the cross targets: installing mingw-w64 later rebuilds the FMU with win64
    stamp = build_hash(model, FMI_VERSION, sanitize, _cross_targets(sanitize)).encode()
    if not force and is_up_to_date(out, stamp):
        return False
    guid = model_guid(model.table)
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        sources, binaries = stage(model, root, source_files, PLATFORM)
        structure = derive_model_structure(model, sources)
        (root / "modelDescription.xml").write_text(
            generate_model_description(model, guid, structure))
        _compile(sources, binaries / f"{model.identifier}.so", sanitize, source_files)
        for target in _cross_targets(sanitize):
            target_dir = root / "binaries" / target.platform
            target_dir.mkdir()
            cross_compile(target, [sources / name for name in source_files],
                          [sources, FMI_HEADERS], target_dir / f"{model.identifier}{target.suffix}",
                          PORTABLE_COMPILE_FLAGS)
        pack(root, out, stamp)
    return True


def stage(model: FmuModel, root: Path, source_files: tuple[str, ...],
          platform: str) -> tuple[Path, Path]:
    """The FMU's folders under ``root``: ``sources/`` with ``source_files``, the headers and the
    generated header, and an empty ``binaries/<platform>/``; returns both."""
    sources = root / "sources"
    binaries = root / "binaries" / platform
    sources.mkdir()
    binaries.mkdir(parents=True)
    for name in source_files + model.header_files():
        shutil.copy2(model.path_of(name), sources / name)
    (sources / GENERATED_HEADER).write_text(generate_header(model.table))
    return sources, binaries


def is_up_to_date(out: Path, stamp: bytes) -> bool:
    """Whether the FMU at ``out`` was built from inputs with the build hash ``stamp``."""
    try:
        with zipfile.ZipFile(out) as existing:
            return existing.comment == stamp
    except (OSError, zipfile.BadZipFile):
        return False


def pack(root: Path, out: Path, stamp: bytes) -> None:
    """Zip the FMU's folder ``root`` into ``out`` (atomically), ``stamp`` as its comment."""
    out.parent.mkdir(parents=True, exist_ok=True)
    partial = out.with_name(out.name + ".partial")
    with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as fmu:
        for path in sorted(root.rglob("*")):
            if path.is_file():
                fmu.write(path, path.relative_to(root).as_posix())
        # The build hash in the archive comment lets the next build skip unchanged work;
        # an archive rewritten by another tool loses it and is rebuilt.
        fmu.comment = stamp
    partial.replace(out)


def _default_text(variable: Variable) -> str:
    """A variable's default as the docs show it: ``1e+07``, ``LuGre (0)``, ``true``."""
    if variable.start is None:
        return ""
    if variable.type == "Enumeration":
        names = {value: name for name, value in variable.items}
        return f"{names[variable.start]} ({variable.start})"
    if variable.discrete:
        return str(variable.start).lower()
    return f"{variable.start:g}"


def interface_table(table: ModelTable) -> str:
    """The FMU's variables as a Markdown table (value reference, causality, unit, default)."""
    refs = value_references(table)
    rows = ["| vr | name | causality | unit | default | check | description |",
            "|---|---|---|---|---|---|---|"]
    for v in fmu_variables(table):
        default = _default_text(v)
        rows.append(f"| {refs[v.name]} | `{v.name}` | {v.causality} | {v.unit or v.type} | {default} "
                    f"| {v.allowed() if v.discrete else v.check or ''} | {v.description} |")
    return "\n".join(rows)
