"""The nominal Chapter 3 system of thesis Section 3.4, shared by the tests."""

import hydrajax as hj
from hydrajax.kernel import SolverSettings

L = 10e-3
ALPHA = 10e-6
PS, PR = 1.6e7, 3.7e5
BETA = 6.1e8
AREA = 5.8e-4
VT = 40e-6
RIP = 1.8e-11
MASS = 20.0
STROKE = 50e-3
KC = 1.9e-12

SUPPLY = hj.Supply(PS, PR)
TIGHT = SolverSettings("tsit5", rtol=1e-9, atol=1e-11, max_steps=200_000)


def full_system(f, lap=0.1 * L, amplitude=1.5 * L, constant_volume=False, beta=BETA,
                mass=MASS, **load):
    valve = hj.UnifiedProportionalValve.symmetric(ALPHA, L, lap)
    cyl = hj.DoubleActingCylinder.symmetric(AREA, VT, STROKE, beta, RIP,
                                            constant_volume=constant_volume)
    return hj.ValveCylinderSystem(valve, cyl, hj.MassSpringDamper(mass, **load), SUPPLY,
                                  hj.OpenLoop(hj.Sine(amplitude, f)))


def simplified_system(f, lap=0.1 * L, amplitude=1.5 * L, mass=MASS):
    valve = hj.PiecewiseLinearValve(ALPHA, L, lap, lap)
    cyl = hj.DoubleActingCylinder.symmetric(AREA, VT, STROKE, BETA, RIP)
    return hj.IncompressibleSystem(valve, cyl, hj.MassSpringDamper(mass), SUPPLY,
                                   hj.OpenLoop(hj.Sine(amplitude, f)))
