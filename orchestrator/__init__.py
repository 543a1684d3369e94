"""hydrocyl: co-simulation of a servo-valve driven differential hydraulic cylinder with LuGre
friction (an FMI 2.0 plant FMU) under the adaptive controller of Tar, Rudas, Bito and Kosuge."""

from importlib.metadata import version

__version__ = version("hydrocyl")  # pyproject.toml holds the number
