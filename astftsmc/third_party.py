"""What the third-party FMUs (fmus/thirdparty/) share: the import of the vehicle
extra, the units of a vehicle's ports and the controller inputs.

Those FMUs only adapt ports: their maths are RotorPy's and drone-controllers',
imported at run time from the host's Python (the vehicle extra,
``pip install -e ".[vehicle]"``). This module itself runs on ``math`` only, like the
rest of the bundled core, and imports the packages only when asked.
"""

import importlib
import os

INSTALL = 'pip install -e ".[vehicle]"'
#: RotorPy's parameter sets: ``vehicle`` -> the module holding its quad_params
ROTORPY_VEHICLES = {"hummingbird": "rotorpy.vehicles.hummingbird_params",
                    "crazyflie": "rotorpy.vehicles.crazyflie_params"}

POSITION = ("x", "y", "z")
VELOCITY = ("vx", "vy", "vz")
QUATERNION = ("qx", "qy", "qz", "qw")      # RotorPy's [i, j, k, w] order
BODY_RATES = ("p", "q", "r")
#: The vehicle state a position controller reads: the plant's outputs of these names.
STATE_INPUTS = POSITION + VELOCITY + QUATERNION + BODY_RATES
#: The trajectory outputs a position controller reads, by derivative order.
REFERENCE_ORDERS = (("x_ref", "y_ref", "z_ref"), ("vx_ref", "vy_ref", "vz_ref"),
                    ("ax_ref", "ay_ref", "az_ref"), ("jx_ref", "jy_ref", "jz_ref"),
                    ("sx_ref", "sy_ref", "sz_ref"))
REFERENCE_INPUTS = sum(REFERENCE_ORDERS, ()) + ("yaw_ref", "dyaw_ref")
_REFERENCE_UNITS = ("m", "m/s", "m/s2", "m/s3", "m/s4")
_REFERENCE_NAMES = ("position", "velocity", "acceleration", "jerk", "snap")


class VehicleExtraMissing(ImportError):
    """A package of the vehicle extra cannot be imported in the host's Python."""


def import_vehicle_extra(fmu, *modules):
    """The imported ``modules`` (a tuple), or VehicleExtraMissing with a one-line
    message naming ``fmu`` (who needs them), the package and how to install it.

    drone-models and drone-controllers refuse to import once scipy was imported
    without SCIPY_ARRAY_API=1, which must be set before scipy is first imported: so
    before RotorPy too, which imports scipy (a no-op when the host has set it)."""
    os.environ.setdefault("SCIPY_ARRAY_API", "1")
    imported = []
    for name in modules:
        try:
            imported.append(importlib.import_module(name))
        except ImportError as e:
            raise VehicleExtraMissing(
                f"{fmu}: {name.split('.')[0]} cannot be imported in this Python ({e}): "
                f"{INSTALL}") from None
        except RuntimeError as e:     # drone-controllers' refusal after scipy
            raise VehicleExtraMissing(
                f"{fmu}: {name.split('.')[0]} refuses to import in this host: "
                f"{' '.join(str(e).split())}") from None
    return tuple(imported)


def rotorpy_params(fmu, vehicle):
    """RotorPy's quad_params of ``vehicle`` (a KeyError for a name it has not)."""
    return import_vehicle_extra(fmu, ROTORPY_VEHICLES[vehicle])[0].quad_params


def vehicle_problems(vehicle):
    """Why ``vehicle`` is not one of RotorPy's parameter sets (empty if it is)."""
    if vehicle in ROTORPY_VEHICLES:
        return []
    return [f"vehicle={vehicle!r} must be " + " or ".join(map(repr, ROTORPY_VEHICLES))]


def declare_controller_inputs(slave):
    """The position controller's inputs on ``slave``: the vehicle state (the
    plant's outputs) and the trajectory (the Trajectory's outputs), same names, so
    that "plant -> controller" and "trajectory -> controller" connect them."""
    units = dict(zip(POSITION, ("m",) * 3)) | dict(zip(VELOCITY, ("m/s",) * 3)) \
        | dict(zip(BODY_RATES, ("rad/s",) * 3))
    for name in STATE_INPUTS:
        if name in QUATERNION:
            slave.declare(name, "input", f"attitude quaternion component {name} "
                          "([i, j, k, w], body to world)", "1",
                          start=1.0 if name == "qw" else 0.0, invalidates=True)
        else:
            slave.declare(name, "input", f"vehicle state {name} (world frame z up; "
                          "p, q, r body rates)", units[name], start=0.0, invalidates=True)
    for names, unit, what in zip(REFERENCE_ORDERS, _REFERENCE_UNITS, _REFERENCE_NAMES):
        for name in names:
            slave.declare(name, "input", f"reference {what} {name[:-4]} (world)",
                          unit, start=0.0, invalidates=True)
    slave.declare("yaw_ref", "input", "reference yaw", "rad", start=0.0, invalidates=True)
    slave.declare("dyaw_ref", "input", "reference yaw rate", "rad/s", start=0.0,
                  invalidates=True)


def controller_inputs(slave):
    """(state, reference): the values of STATE_INPUTS and REFERENCE_INPUTS."""
    attributes = slave.__dict__
    return (tuple(attributes[n] for n in STATE_INPUTS),
            tuple(attributes[n] for n in REFERENCE_INPUTS))
