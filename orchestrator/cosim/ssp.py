"""The closed loop of a scenario as an SSP 1.0 file (System Structure and Parameterization, the
Modelica Association's standard; docs/controller-fmu.md#the-closed-loop-as-an-ssp).

The archive holds ``SystemStructure.ssd`` and the three FMUs in ``resources/``: the plant
(HydraulicCylinderLuGre), the controller (AdaptiveController, with the scenario's sensor noise
when noisy) and the scenario's signals (ScenarioSignals: the nominal trajectory and the
disturbance). The SSD connects the plant's measurements to the controller, the nominal
trajectory to the controller, F_d to the plant and U back to the plant; each component carries
the scenario's parameters as inline parameter bindings; DefaultExperiment gives the duration and,
in the Open Simulation Platform's annotation that libcosim reads, the control period as the
fixed step; the system's OpenModelica annotation gives OMSimulator its fixed-step master
(oms:FixedStepMaster) with the same step. The plant's position is its connector ``y``, the
nominal position the scenario component's ``y_nom``.

Every FMU computes at a communication point from what it was given there, and the controller's
U of the samples at t_k is its output after its step from t_k, so the master decides the delay:
a Gauss-Seidel master stepping the controller before the plant gives ``hydrocyl run``'s loop, a
Jacobi master (every FMU stepped from the outputs at t_k, as fmpy's and libcosim's are) gives
``hydrocyl run --master jacobi`` (ControllerSettings.master), and with fmpy's and libcosim's
starts and clocks ``--master fmpy`` and ``--master libcosim``.
"""
from __future__ import annotations

import zipfile
from pathlib import Path
from xml.etree import ElementTree

import fmpy

from hydrocyl import __version__
from hydrocyl.control.trajectory import TRAJECTORY_KINDS, AsymptoticTrajectory
from hydrocyl.cosim.controller_fmu import DEFAULT_CONTROLLER_FMU, controller_parameters
from hydrocyl.cosim.plant import parameter_values
from hydrocyl.cosim.scenario import Scenario
from hydrocyl.errors import UserError
from hydrocyl.paths import (CONTROLLER_IDENTIFIER, DEFAULT_FMU, PLANT_IDENTIFIER,
                            SCENARIO_SIGNALS_IDENTIFIER, default_fmu)

DEFAULT_SCENARIO_SIGNALS_FMU = default_fmu(2, SCENARIO_SIGNALS_IDENTIFIER)
KINDS = tuple(TRAJECTORY_KINDS)
NAMESPACES = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
              "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
              "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
              "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
              "oms": "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd"}
# component name -> (model identifier, its connectors: (name, kind))
COMPONENTS = {
    "plant": (PLANT_IDENTIFIER, [("U", "input"), ("F_d", "input"), ("y", "output"),
                                 ("v", "output"), ("a", "output"), ("jerk", "output"),
                                 ("p_A", "output"), ("p_B", "output")]),
    "controller": (CONTROLLER_IDENTIFIER, [
        ("y", "input"), ("v", "input"), ("a", "input"), ("p_A", "input"), ("p_B", "input"),
        ("jerk", "input"), ("y_nom", "input"), ("v_nom", "input"), ("a_nom", "input"),
        ("jerk_nom", "input"), ("U", "output"), ("beta", "output"),
        ("S_minus_I_norm", "output")]),
    "scenario": (SCENARIO_SIGNALS_IDENTIFIER, [
        ("y_nom", "output"), ("v_nom", "output"), ("a_nom", "output"), ("jerk_nom", "output"),
        ("F_d", "output")]),
}
# (start component, connector, end component, connector)
CONNECTIONS = ([("plant", name, "controller", name)
                for name in ("y", "v", "a", "p_A", "p_B", "jerk")]
               + [("scenario", name, "controller", name)
                  for name in ("y_nom", "v_nom", "a_nom", "jerk_nom")]
               + [("scenario", "F_d", "plant", "F_d"), ("controller", "U", "plant", "U")])


def scenario_signals_parameters(scenario: Scenario) -> dict[str, float | int]:
    """The ScenarioSignals FMU's parameters for the scenario's trajectory and disturbance (the
    Integer trajectory: the kind's index in TRAJECTORY_KINDS)."""
    trajectory, disturbance = scenario.trajectory, scenario.disturbance
    if isinstance(trajectory, AsymptoticTrajectory):
        kind, reals = KINDS.index("asymptotic"), {"y_start": trajectory.y_start, "y_end": trajectory.y_end,
                                     "time_constant": trajectory.time_constant}
    else:
        kind, reals = KINDS.index("periodic"), {"y_start": trajectory.y_start,
                                   "amplitude": trajectory.amplitude,
                                   "frequency": trajectory.frequency}
    reals |= {"F_d_constant": disturbance.constant, "F_d_amplitude": disturbance.amplitude,
              "F_d_frequency": disturbance.frequency, "F_d_phase": disturbance.phase,
              "delta": scenario.controller.delta}
    return {"trajectory": kind} | {name: float(value) for name, value in reals.items()}


def system_parameters(scenario: Scenario, noisy: bool) -> dict[str, dict[str, object]]:
    """Each component's parameters (component name -> name -> value, SI; an Enumeration's by
    its item's name)."""
    settings = scenario.controller
    if settings.disturbance_hold != "zero":
        raise UserError(f"{scenario.name}: disturbance_hold = {settings.disturbance_hold!r}: the "
                        "SSP's connections hold F_d over a step (zero)")
    if settings.control_delay:
        raise UserError(f"{scenario.name}: control_delay = {settings.control_delay}: in the SSP "
                        "the master decides the delay (none Gauss-Seidel, one period Jacobi)")
    if settings.master != "gauss_seidel":
        raise UserError(f"{scenario.name}: master = {settings.master!r}: in the SSP the master "
                        "that runs it decides its semantics")
    if scenario.variables:
        raise UserError(f"{scenario.name}: the SSP holds this project's plant FMU, whose "
                        "variables need no mapping")
    return {"plant": dict(scenario.plant_overrides()),
            "controller": controller_parameters(scenario, noisy),
            "scenario": scenario_signals_parameters(scenario)}


def _element(parent, tag: str, **attributes):
    prefix, name = tag.split(":")
    return ElementTree.SubElement(parent, f"{{{NAMESPACES[prefix]}}}{name}",
                                  {k: str(v) for k, v in attributes.items()})


def bound_value(variable, value) -> tuple[str, str]:
    """(the ssv element, its value attribute) binding ``value`` to the model variable: a Real as
    ssv:Real, an Integer as ssv:Integer, an Enumeration as ssv:Integer with the item's value
    (what fmpy sets through fmi2SetInteger; libcosim 0.0.6 ignores Enumeration variables, which
    is why the controller's and the scenario's codes are Integers), a Boolean as ssv:Boolean."""
    ((kind, [(_, number)]),) = parameter_values({variable.name: variable},
                                                {variable.name: value}).items()
    if kind == "Real":
        return "ssv:Real", repr(number)
    if kind == "Boolean":
        return "ssv:Boolean", "true" if number else "false"
    return "ssv:Integer", str(number)


def system_structure(scenario: Scenario, noisy: bool, variables: dict[str, dict]) -> str:
    """The text of SystemStructure.ssd for the scenario's closed loop; ``variables``: each
    component's model variables by name (the types of its parameters)."""
    for prefix, uri in NAMESPACES.items():
        ElementTree.register_namespace(prefix, uri)
    parameters = system_parameters(scenario, noisy)
    mode = scenario.controller.mode
    name = f"{scenario.name}_{mode}" + (f"_{scenario.noise_case}" if noisy else "")
    root = ElementTree.Element(f"{{{NAMESPACES['ssd']}}}SystemStructureDescription",
                               {"version": "1.0", "name": name,
                                "generationTool": f"hydrocyl export-ssp {__version__}"})
    system = _element(root, "ssd:System", name="closed_loop",
                      description=f"{scenario.description} (mode {mode}"
                      + (f", sensor noise: {scenario.noise_case})" if noisy else ")"))
    elements = _element(system, "ssd:Elements")
    for component, (identifier, connectors) in COMPONENTS.items():
        element = _element(elements, "ssd:Component", name=component,
                           type="application/x-fmu-sharedlibrary",
                           source=f"resources/{identifier}.fmu")
        listed = _element(element, "ssd:Connectors")
        for name, kind in connectors:
            _element(_element(listed, "ssd:Connector", name=name, kind=kind), "ssc:Real")
        binding = _element(_element(element, "ssd:ParameterBindings"), "ssd:ParameterBinding")
        values = _element(binding, "ssd:ParameterValues")
        parameter_set = _element(values, "ssv:ParameterSet", version="1.0", name=component)
        listed = _element(parameter_set, "ssv:Parameters")
        for name, value in parameters[component].items():
            tag, text = bound_value(variables[component][name], value)
            _element(_element(listed, "ssv:Parameter", name=name), tag, value=text)
    connections = _element(system, "ssd:Connections")
    for start, start_connector, end, end_connector in CONNECTIONS:
        _element(connections, "ssd:Connection", startElement=start, startConnector=start_connector,
                 endElement=end, endConnector=end_connector)
    # OMSimulator imports a system only with its master in its own annotation; it hands the
    # tolerance to fmi2SetupExperiment, so the plant's own rtol
    annotation = _element(_element(system, "ssd:Annotations"), "ssc:Annotation",
                          type="org.openmodelica")
    _element(_element(_element(annotation, "oms:Annotations"), "oms:SimulationInformation"),
             "oms:FixedStepMaster", description="oms-ma", stepSize=repr(scenario.controller.delta),
             relativeTolerance=repr(float(variables["plant"]["rtol"].start)))
    experiment = _element(root, "ssd:DefaultExperiment", startTime=0.0,
                          stopTime=repr(float(scenario.duration)))
    annotation = _element(_element(experiment, "ssd:Annotations"), "ssc:Annotation",
                          type="com.opensimulationplatform")
    _element(_element(annotation, "osp:Algorithm"), "osp:FixedStepAlgorithm",
             baseStepSize=repr(scenario.controller.delta))
    ElementTree.indent(root)
    return ElementTree.tostring(root, encoding="unicode", xml_declaration=True) + "\n"


def export_ssp(scenario: Scenario, noisy: bool, out: str | Path, *,
               plant_fmu: str | Path = DEFAULT_FMU,
               controller_fmu: str | Path = DEFAULT_CONTROLLER_FMU,
               scenario_fmu: str | Path = DEFAULT_SCENARIO_SIGNALS_FMU) -> Path:
    """Write the scenario's closed loop (its controller mode, with its sensor noise when
    ``noisy``) to the SSP file ``out``; returns its path."""
    fmus = {PLANT_IDENTIFIER: Path(plant_fmu), CONTROLLER_IDENTIFIER: Path(controller_fmu),
            SCENARIO_SIGNALS_IDENTIFIER: Path(scenario_fmu)}
    for identifier, path in fmus.items():
        if not path.is_file():
            raise UserError(f"no {identifier} FMU at {path}: build it with 'hydrocyl build-fmu'")
    variables = {component: {v.name: v for v in
                             fmpy.read_model_description(str(fmus[identifier])).modelVariables}
                 for component, (identifier, _) in COMPONENTS.items()}
    text = system_structure(scenario, noisy, variables)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("SystemStructure.ssd", text)
        for identifier, path in fmus.items():
            archive.write(path, f"resources/{identifier}.fmu")
    return out
