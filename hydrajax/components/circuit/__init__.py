"""Circuit elements: one per file, each connecting circuit nodes by named ports.

The assembly of nodes and elements into one system is
:class:`hydrajax.systems.Circuit`."""

from .accumulator import GasAccumulator as GasAccumulator
from .base import AbstractElement as AbstractElement, AbstractTwoPortElement as AbstractTwoPortElement
from .check_valve import CheckValve as CheckValve
from .compensated_pump import CompensatedPump as CompensatedPump
from .counterbalance_valve import CounterbalanceValve as CounterbalanceValve
from .cylinder import CylinderActuator as CylinderActuator
from .directional_valve import DirectionalValve as DirectionalValve
from .feedback import SensedController as SensedController
from .fixed_pump import FixedDisplacementPump as FixedDisplacementPump
from .fluid import Fluid as Fluid
from .line import Line as Line
from .motor import HydraulicMotor as HydraulicMotor
from .node import Node as Node, PressureSource as PressureSource
from .orifice import FixedOrifice as FixedOrifice
from .relief_valve import ReliefValve as ReliefValve
