"""Vehicle parameter sets of the Multirotor plant (issue 20), in RotorPy's terms.

Each set is a dict with RotorPy's ``quad_params`` keys (rotorpy/vehicles/*_params.py),
except that ``rotor_pos`` is one (x, y) pair per rotor (m, body frame; every rotor
lies in the body x-y plane through the centre of mass, as in every RotorPy set) and
the inertia is diagonal (RotorPy's sets have Ixy = Ixz = Iyz = 0). Two keys are ours:

- ``thrust_curve``: "quadratic", RotorPy's T = k_eta w^2 and Q = k_m w^2 (w in
  rad/s), or "rpm_polynomial", drone-models' T = a + b n + c n^2 and Q = a' + b' n +
  c' n^2 in the rotor speed n in rpm, coefficients ``rpm2thrust`` (N, N/rpm,
  N/rpm^2) and ``rpm2torque`` (N.m ...). A "quadratic" set carries zero polynomials
  and an "rpm_polynomial" set carries k_eta, k_m = the quadratic coefficients in
  rad/s (for allocators that assume the quadratic form); the curve not chosen is
  not used by the plant.
- ``source``: where the values come from.

Pure Python on ``math`` only: the FMUs bundle this module.
"""

from math import pi, sqrt

from .paper import J_PAPER

#: rpm per rad/s
RPM_PER_RAD_S = 60.0 / (2.0 * pi)
#: The values of ``thrust_curve``, numbered as the kernels know them.
THRUST_CURVES = ("quadratic", "rpm_polynomial")

_S = 0.70710678118      # RotorPy's 1/sqrt(2), as written in its _params.py files


def _x_frame(d):
    """RotorPy's rotor positions of an arm length d: rotor 1 front left (+x, +y),
    2 front right, 3 back right, 4 back left (rotorpy/vehicles/hummingbird_params.py)."""
    return ((d * _S, d * _S), (d * _S, -d * _S), (-d * _S, -d * _S), (-d * _S, d * _S))


_NO_POLYNOMIAL = (0.0, 0.0, 0.0)

#: rotorpy/vehicles/hummingbird_params.py (RotorPy 3.0.0): the AscTec Hummingbird
HUMMINGBIRD = {
    "mass": 0.500, "Ixx": 3.65e-3, "Iyy": 3.68e-3, "Izz": 7.03e-3,
    "rotor_pos": _x_frame(0.17), "rotor_directions": (1, -1, 1, -1),
    "c_Dx": 0.5e-2, "c_Dy": 0.5e-2, "c_Dz": 1e-2,
    "k_eta": 5.57e-06, "k_m": 1.36e-07, "k_d": 1.19e-04, "k_z": 2.32e-04,
    "k_h": 3.39e-3, "k_flap": 0.0,
    "tau_m": 0.005, "rotor_speed_min": 0.0, "rotor_speed_max": 1500.0,
    "thrust_curve": "quadratic", "rpm2thrust": _NO_POLYNOMIAL,
    "rpm2torque": _NO_POLYNOMIAL,
    "source": "rotorpy/vehicles/hummingbird_params.py (RotorPy 3.0.0)",
}

#: rotorpy/vehicles/crazyflie_params.py (RotorPy 3.0.0): the Crazyflie 2.0
CRAZYFLIE = {
    "mass": 0.03, "Ixx": 1.43e-5, "Iyy": 1.43e-5, "Izz": 2.89e-5,
    "rotor_pos": _x_frame(0.043), "rotor_directions": (1, -1, 1, -1),
    "c_Dx": 0.0, "c_Dy": 0.0, "c_Dz": 0.0,
    "k_eta": 2.3e-08, "k_m": 7.8e-10, "k_d": 10.2506e-07, "k_z": 7.553e-07,
    "k_h": 0.0, "k_flap": 0.0,
    "tau_m": 0.072, "rotor_speed_min": 0.0, "rotor_speed_max": 2500.0,
    "thrust_curve": "quadratic", "rpm2thrust": _NO_POLYNOMIAL,
    "rpm2torque": _NO_POLYNOMIAL,
    "source": "rotorpy/vehicles/crazyflie_params.py (RotorPy 3.0.0)",
}


def rotor_speed_for_thrust(poly, thrust):
    """The rotor speed (rad/s) at which a + b n + c n^2 = thrust (the larger root)."""
    a, b, c = poly
    n = (-b + sqrt(b * b - 4.0 * c * (a - thrust))) / (2.0 * c)
    return n / RPM_PER_RAD_S


# drone_models/data/params.toml [cf2x_L250] (drone-models 0.1.0): the Crazyflie 2.x
# with the L250 propellers, identified by U. Toronto's Dynamic Systems Lab
_CF2X_L = 0.03253                  # "L", the moment arm about x and about y (m)
_CF2X_THRUST = (0.0, -5.382196214637237e-7, 2.4582929831265485e-10)
_CF2X_TORQUE = (0.0, 1.410454111996297e-9, 1.4592584373980652e-12)
CF2X_L250 = {
    "mass": 0.0319, "Ixx": 16.8e-6, "Iyy": 16.8e-6, "Izz": 29.8e-6,
    # its mixing_matrix rows [-1,-1,1,1] (roll = sum y F) and [-1,1,1,-1]
    # (pitch = -sum x F) times L place rotor 1 at (L, -L), 2 (-L, -L), 3 (-L, L),
    # 4 (L, L); its yaw row [-1,1,-1,1] is RotorPy's rotor_directions
    "rotor_pos": ((_CF2X_L, -_CF2X_L), (-_CF2X_L, -_CF2X_L), (-_CF2X_L, _CF2X_L),
                  (_CF2X_L, _CF2X_L)),
    "rotor_directions": (-1, 1, -1, 1),
    # drone-models' first-principles drag is linear (drag_matrix) and has no rotor
    # drag: not RotorPy's form, so none here
    "c_Dx": 0.0, "c_Dy": 0.0, "c_Dz": 0.0,
    "k_eta": _CF2X_THRUST[2] * RPM_PER_RAD_S ** 2,
    "k_m": _CF2X_TORQUE[2] * RPM_PER_RAD_S ** 2,
    "k_d": 0.0, "k_z": 0.0, "k_h": 0.0, "k_flap": 0.0,
    # rotor_dyn_coef_simple = 6.886705423469015 1/s: its symmetric first-order rotor
    # model (the first-principles model's spin-up/spin-down pair is not followed)
    "tau_m": 1.0 / 6.886705423469015,
    # thrust_min = 0.012817578393224994 N and thrust_max = 0.12 N per motor
    "rotor_speed_min": rotor_speed_for_thrust(_CF2X_THRUST, 0.012817578393224994),
    "rotor_speed_max": rotor_speed_for_thrust(_CF2X_THRUST, 0.12),
    "thrust_curve": "rpm_polynomial", "rpm2thrust": _CF2X_THRUST,
    "rpm2torque": _CF2X_TORQUE,
    "source": "drone_models/data/params.toml [cf2x_L250] (drone-models 0.1.0)",
}

#: The paper's inertia (astftsmc.paper.CASE2.J_plant, Table 1) on the Hummingbird's
#: frame, rotors, motors and drag: the paper gives no mass, geometry or rotors. Its
#: J is about 15 times the Hummingbird's, so a 0.5 kg vehicle with it is not a real
#: one; it is the paper's attitude dynamics on rotors.
PAPER = dict(HUMMINGBIRD, Ixx=J_PAPER[0], Iyy=J_PAPER[1], Izz=J_PAPER[2],
             source="astftsmc.paper.J_PAPER (the paper's Table 1) on "
                    "rotorpy/vehicles/hummingbird_params.py's other values")

VEHICLES = {"hummingbird": HUMMINGBIRD, "crazyflie": CRAZYFLIE, "cf2x_L250": CF2X_L250,
            "paper": PAPER}
