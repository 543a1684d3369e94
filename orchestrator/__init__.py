"""hydrocyl: co-simulation of a servo-valve driven differential hydraulic cylinder with LuGre
friction (an FMI 2.0 plant FMU) under the adaptive controller of Tar, Rudas, Bito and Kosuge."""

__version__ = "0.1.0"
