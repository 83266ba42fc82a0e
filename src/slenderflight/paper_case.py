"""The paper's test case, and the one place holding the data the paper leaves out.

Stated in the paper (Table 4 and Sec. 3): aft section 25 kg, forward section 75 kg, both
2.5 m long with EI = 3.33e5 N m^2 (G and I_o of Table 4 are those of uniform sections:
10 and 30 kg/m); K = 6e5 N m/rad; freeplay 0.2 deg; 30 kN thrust for 5 s at the tail;
initial speed 400 m/s at 45 deg; two bending modes per section.

Not stated, reconstructed here (reasoning in ``docs/lift_distribution.md``):

* body diameter 0.2 m, so ``S = pi d^2 / 4``;
* lift-slope distribution (the paper's Fig. 2) from slender-body theory,
  ``dC_N/dx = (2/S) dA/dx`` per radian: a conical nose of 3 calibres on the forward section
  (total 2 per radian, centre of pressure 2/3 of the nose length behind the tip), zero on
  the cylinder, and a cruciform tail-fin set at the aft end of the aft section whose
  normal-force slope follows Barrowman's fin formula;
* sea-level ISA density 1.225 kg/m^3, constant.

``LIFT_SCALE`` is the single calibration factor: it multiplies the whole distribution and is
set so that two modes per section give the paper's divergence speed, 2475 m/s
(``docs/lift_distribution.md``).
"""

from __future__ import annotations

import math

import numpy as np

from slenderflight.case import Case

BODY_DIAMETER = 0.2  # m
REFERENCE_AREA = math.pi * BODY_DIAMETER**2 / 4.0  # m^2
NOSE_LENGTH = 3.0 * BODY_DIAMETER  # m, conical nose of 3 calibres
FIN_COUNT = 4
FIN_SPAN = 0.08  # m, exposed semi-span of each fin
FIN_ROOT_CHORD = 0.25  # m
FIN_TIP_CHORD = 0.125  # m
FIN_MID_CHORD_LENGTH = 0.08  # m, length of the mid-chord line
SEA_LEVEL_DENSITY = 1.225  # kg/m^3
LIFT_SCALE = 0.28314  # calibrated: two modes per section give U_div = 2475 m/s (paper Table 5)

SECTION_LENGTH = 2.5  # m
GRAVITY = 9.80665  # m/s^2, standard gravity
AFT_MASS_PER_LENGTH = 10.0  # kg/m  (25 kg)
FORWARD_MASS_PER_LENGTH = 30.0  # kg/m  (75 kg)
BENDING_STIFFNESS = 3.33e5  # N m^2


def barrowman_fin_slope(
    count: int, span: float, root: float, tip: float, mid_chord: float, diameter: float
) -> float:
    """Normal-force slope of a fin set per radian, referred to the body cross-section.

    Barrowman & Barrowman (1966), "The theoretical prediction of the center of pressure",
    with the fin-body interference factor ``1 + r / (s + r)``.
    """
    radius = diameter / 2.0
    fins = 4.0 * count * (span / diameter) ** 2
    fins /= 1.0 + math.sqrt(1.0 + (2.0 * mid_chord / (root + tip)) ** 2)
    return fins * (1.0 + radius / (span + radius))


def nose_lift_slope(
    x_from_joint: np.ndarray, section_length: float, nose_length: float = NOSE_LENGTH
) -> np.ndarray:
    """Slender-body lift slope of the conical nose [1/(m rad)] on the forward section.

    With ``s`` the distance from the tip and ``A = S (s / l_n)^2``,
    ``(2/S) dA/ds = 4 s / l_n^2`` on the nose and zero on the cylinder behind it.
    """
    s = section_length - np.asarray(x_from_joint, float)
    return np.where(s <= nose_length, 4.0 * s / nose_length**2, 0.0)


def fin_set_slope() -> float:
    """Normal-force slope of the tail-fin set of the reconstruction [1/rad]."""
    return barrowman_fin_slope(
        FIN_COUNT, FIN_SPAN, FIN_ROOT_CHORD, FIN_TIP_CHORD, FIN_MID_CHORD_LENGTH, BODY_DIAMETER
    )


def lift_tables(
    scale: float = LIFT_SCALE,
    *,
    nose_length: float = NOSE_LENGTH,
    fin_slope: float | None = None,
) -> tuple[dict, dict]:
    """Lift-slope tables ``{x, value}`` of the aft and forward sections (x from the joint).

    ``nose_length`` and ``fin_slope`` (default: Barrowman's value for the fin set) exist for
    sensitivity studies; the example uses the defaults.
    """
    length = SECTION_LENGTH
    fin_total = fin_set_slope() if fin_slope is None else fin_slope
    ramp = 0.005  # m; the fin loading rises over 5 mm ahead of the root leading edge
    fin_start = length - FIN_ROOT_CHORD
    fin_x = [0.0, fin_start - ramp, fin_start, length]
    fin_level = fin_total / (FIN_ROOT_CHORD + ramp / 2.0)
    aft = {"x": fin_x, "value": [0.0, 0.0, scale * fin_level, scale * fin_level]}
    nose_start = length - nose_length
    fwd_x = np.array([0.0, nose_start - ramp, nose_start, length])
    fwd_values = nose_lift_slope(fwd_x, length, nose_length)
    fwd_values[1] = 0.0  # the cylinder carries no load; the nose base rises over the ramp
    fwd_values *= 2.0 / np.trapezoid(fwd_values, fwd_x)  # keep the slender-body total, 2/rad
    forward = {"x": fwd_x.tolist(), "value": [scale * float(v) for v in fwd_values]}
    return aft, forward


def paper_case_dict(n_modes: int = 2, **lift_options) -> dict:
    """The built-in example as a plain dictionary (what ``slenderflight example`` writes).

    ``lift_options`` go to :func:`lift_tables` (sensitivity studies only).
    """
    aft_lift, fwd_lift = lift_tables(**lift_options)
    return {
        "schema_version": 1,
        "name": "paper-test-case",
        "gravity": GRAVITY,
        "sections": [
            {
                "name": "aft",
                "length": SECTION_LENGTH,
                "mass_per_length": AFT_MASS_PER_LENGTH,
                "bending_stiffness": BENDING_STIFFNESS,
                "lift_slope": aft_lift,
                "n_modes": n_modes,
            },
            {
                "name": "forward",
                "length": SECTION_LENGTH,
                "mass_per_length": FORWARD_MASS_PER_LENGTH,
                "bending_stiffness": BENDING_STIFFNESS,
                "lift_slope": fwd_lift,
                "n_modes": n_modes,
            },
        ],
        "joint": {"stiffness": 6.0e5, "freeplay_total_deg": 0.2},
        "aerodynamics": {
            "reference_area": REFERENCE_AREA,
            "atmosphere": "constant",
            "density": SEA_LEVEL_DENSITY,
        },
        "thrust": {"force": 30_000.0, "burn_time": 5.0},
        "initial": {"speed": 400.0, "launch_angle_deg": 45.0},
        "solver": {"max_time": 600.0, "sample_rate": 200.0},
    }


def paper_case(n_modes: int = 2) -> Case:
    """The built-in example as a validated :class:`Case` (``CaseError`` if ``n_modes`` is
    out of range)."""
    from slenderflight.io import case_from_dict

    return case_from_dict(paper_case_dict(n_modes), source="(built-in paper case)")
