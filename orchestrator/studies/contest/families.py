"""The controller families' settings: points of their search spaces, the controller keys a
setting sets, and the retuning a user would try (scaling the poles or the feedback gains).

A setting is a dict of the family's parameters (names of the contest file's [space]); the
search moves in the unit cube of those parameters (``Dimension.value``), log-scaled where the
range says so."""
from __future__ import annotations

import math

from hydrocyl.studies.contest.spec import Dimension

POLE_FAMILIES = ("none", "fixed", "varying", "model_rough", "model_exact")
# What scaling by a factor multiplies, per family: the poles (w, the slowest root) of the
# PID^var families; the PID's K_p (T_i, T_d kept, so every gain of the loop scales); the
# feedforward loop's feedback gains K_p and K_load (its feedforward K_v kept).
SCALED = {**{mode: ("w",) for mode in POLE_FAMILIES}, "pid": ("K_p",),
          "feedforward": ("ff_K_p", "ff_K_load")}
ZIEGLER_NICHOLS = "Ziegler-Nichols"


def setting_at(dimensions: tuple[Dimension, ...], cube: list[float]) -> dict[str, float]:
    """The setting at a point of the unit cube (memory_steps a whole number)."""
    setting = {}
    for dimension, u in zip(dimensions, cube):
        value = dimension.value(min(1.0, max(0.0, float(u))))
        setting[dimension.name] = float(round(value)) if dimension.name == "memory_steps" else value
    return setting


def cube_of(dimensions: tuple[Dimension, ...], setting: dict[str, float]) -> list[float]:
    """The unit-cube point of a setting, clipped into the cube (a scaled setting may be outside)."""
    cube = []
    for d in dimensions:
        v = setting[d.name]
        u = (math.log(v / d.low) / math.log(d.high / d.low) if d.log
             else (v - d.low) / (d.high - d.low))
        cube.append(min(1.0, max(0.0, u)))
    return cube


def scaled(mode: str, setting: dict[str, float], factor: float) -> dict[str, float]:
    return setting | {name: setting[name] * factor for name in SCALED[mode]}


def poles(setting: dict[str, float]) -> list[float]:
    """poles = -w (1, 1 + s, 1 + 2 s) (1/s)."""
    w, s = setting["w"], setting["s"]
    return [-w, -w * (1.0 + s), -w * (1.0 + 2.0 * s)]


def controller_keys(mode: str, setting: dict[str, float] | None, delta: float) -> dict:
    """The scenario's controller keys (dotted) that a setting of the family sets; None: the
    Ziegler-Nichols PID (pid_gains empty, tuned for the run's plant)."""
    if setting is None:
        return {"controller.pid_gains": []}
    if mode == "pid":
        return {"controller.pid_gains": [setting["K_p"], setting["T_i"], setting["T_d"]]}
    if mode == "feedforward":
        return {"controller.feedforward_gains": [setting[k] for k in
                                                 ("ff_K_v", "ff_K_p", "ff_T_i", "ff_K_load")]}
    keys = {"controller.poles": poles(setting)}
    for name in ("gamma", "A", "dummy"):
        if name in setting:
            keys[f"controller.{name}"] = setting[name]
    if "memory_steps" in setting:
        keys["controller.memory"] = round(setting["memory_steps"]) * delta
    return keys


def label(setting: dict[str, float] | None) -> str:
    """The setting as one short text (the fronts' ``setting`` column)."""
    if setting is None:
        return ZIEGLER_NICHOLS
    return " ".join(f"{name}={value:.4g}" for name, value in setting.items())
