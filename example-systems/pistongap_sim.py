"""Drive the PistonGap FMU from Python (fmpy): the reference pump's operating point and the
ideal valve-plate pressure of reference-pump.md. Used by the examples and the Python tests."""

import numpy as np

RPM = np.pi / 30.0

#: The FMU's inputs, as a structured array's fields for fmpy.
INPUTS = [("time", float), ("shaft_speed", float), ("p_DC", float), ("swash_angle", float),
          ("p_DC_lead", float), ("p_DC_trail", float)]
#: The pitch angle of the reference pump's nine pistons, rad.
PITCH = 2 * np.pi / 9

#: The reference operating point (reference-pump.md).
REFERENCE = dict(speed_rpm=2500.0, p_hp=320e5, p_lp=1e5, swash_deg=14.0)


def valve_plate_pressure(phi, p_hp=320e5, p_lp=1e5, transition_deg=20.0):
    """Ideal valve plate: p_lp over the suction stroke (180..360 deg), p_hp over the
    displacement stroke (0..180 deg), linear transitions of `transition_deg` centred at
    ODC (0 deg) and IDC (180 deg). `phi` in rad, any range."""
    d = np.degrees(np.asarray(phi, dtype=float)) % 360.0
    ramp = lambda x: np.clip((x + transition_deg / 2.0) / transition_deg, 0.0, 1.0)
    # Up around ODC (0 and 360 deg), down around IDC (180 deg).
    return p_lp + (p_hp - p_lp) * (ramp(d) - ramp(d - 180.0) + ramp(d - 360.0))


def reference_inputs(revolutions=1.0, points_per_degree=4, speed_rpm=2500.0, p_hp=320e5, p_lp=1e5, swash_deg=14.0):
    """Input signal (structured array for fmpy) over `revolutions` at constant speed; the
    neighbouring chambers (`p_DC_lead`, `p_DC_trail`) on the same valve plate, one pitch angle
    (40°) ahead and behind."""
    omega = speed_rpm * RPM
    t_end = revolutions * 2.0 * np.pi / omega
    t = np.linspace(0.0, t_end, int(round(revolutions * 360 * points_per_degree)) + 1)
    sig = np.zeros(len(t), dtype=INPUTS)
    sig["time"] = t
    sig["shaft_speed"] = omega
    sig["p_DC"] = valve_plate_pressure(omega * t, p_hp, p_lp)
    sig["p_DC_lead"] = valve_plate_pressure(omega * t + PITCH, p_hp, p_lp)
    sig["p_DC_trail"] = valve_plate_pressure(omega * t - PITCH, p_hp, p_lp)
    sig["swash_angle"] = np.radians(swash_deg)
    return sig, t_end


OUTPUTS = [
    "shaft_angle", "F_friction", "M_friction", "Q_leak", "Q_leak_DC", "P_loss", "P_loss_mech", "P_loss_vol",
    "Q_leak_mean", "P_loss_mean", "F_friction_mean", "V_leak", "E_loss", "h_min_film", "p_max_film",
    "e_DC_x", "e_DC_y", "e_case_x", "e_case_y", "F_correction_ratio", "l_gap", "F_side", "balance_residual",
]
