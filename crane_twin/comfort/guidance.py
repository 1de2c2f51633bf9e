"""Interpretation of the indices: ISO 2631-1 comfort scale and health guidance.

Every threshold carries its source in the output, because these are the
numbers a reader will quote.
"""
from __future__ import annotations

import math
from collections.abc import Mapping

from crane_twin.comfort.timebase import check_number
from crane_twin.errors import SignalError

#: ISO 2631-1:1997 Annex C.2.3: (lower, upper) [m/s²] of each comfort class.
#: The standard's classes overlap on purpose; a value may be in two.
COMFORT_SCALE = (
    ("not uncomfortable", 0.0, 0.315),
    ("a little uncomfortable", 0.315, 0.63),
    ("fairly uncomfortable", 0.5, 1.0),
    ("uncomfortable", 0.8, 1.6),
    ("very uncomfortable", 1.25, 2.5),
    ("extremely uncomfortable", 2.0, math.inf),
)
COMFORT_SOURCE = ("ISO 2631-1:1997 Annex C.2.3 (overall vibration total value, "
                  "public transport reactions; classes overlap)")

#: Directive 2002/44/EC Art. 3(2), whole-body vibration, 8-h reference period.
EU_A8_ACTION, EU_A8_LIMIT = 0.5, 1.15          # [m/s²]
EU_VDV_ACTION, EU_VDV_LIMIT = 9.1, 21.0        # [m/s^1.75]
EU_SOURCE = ("Directive 2002/44/EC Art. 3(2): daily exposure action / limit value, "
             "A(8) 0.5 / 1.15 m/s², VDV 9.1 / 21 m/s^1.75; highest of 1.4 a_wx, "
             "1.4 a_wy, a_wz (Annex A)")
#: ISO 2631-1:1997 Annex B.3.1, Figure B.1: caution zone at 8 h [m/s²], scaled
#: with eq. (B.1) a_w T^(1/2) = const; VDV zone (eq. B.2) [m/s^1.75].
ISO_HGCZ_RMS_8H = (0.43, 0.87)
ISO_HGCZ_VDV = (8.5, 17.0)
ISO_SOURCE = ("ISO 2631-1:1997 Annex B.3.1, Figure B.1: health guidance caution zone, "
              "eq. (B.1) 0.43-0.87 m/s² at 8 h scaled by (8 h / T)^(1/2); eq. (B.2) "
              "8.5-17 m/s^1.75 VDV")
#: ISO 2631-1:1997 clause 7.2.3: multiplying factors for health, seated.
HEALTH_FACTORS = {"x": 1.4, "y": 1.4, "z": 1.0}


def comfort_scale(value: float | None) -> dict:
    """ISO 2631-1 Annex C comfort classes for an overall weighted RMS [m/s²].

    Returns
    -------
    dict
        ``label`` (the class, or two overlapping classes joined by " / "),
        ``classes`` (list), ``value_m_s2`` and ``source``.
    """
    if value is None:
        return {"label": None, "classes": [], "value_m_s2": None, "source": COMFORT_SOURCE}
    value = check_number(value, "comfort value (overall weighted RMS)", "m/s²",
                         allow_minimum=True)
    classes = [name for name, lo, hi in COMFORT_SCALE if lo <= value < hi]
    return {"label": " / ".join(classes), "classes": classes, "value_m_s2": float(value),
            "source": COMFORT_SOURCE}


def _band(value, action, limit, names):
    if value < action:
        return names[0]
    return names[1] if value < limit else names[2]


def health_guidance(rms: dict, vdv: dict, measured_s: float, daily_exposure_h: float = 8.0,
                    location: str = "seat") -> dict:
    """Daily exposure A(8) and VDV against the EU and ISO 2631-1 guidance.

    The measurement is taken as representative of the whole daily exposure
    (the usual assumption; say so when reporting).

    Parameters
    ----------
    rms, vdv : dict
        Per-axis frequency-weighted RMS [m/s²] and VDV [m/s^1.75] at the seat
        surface, keys ``"x" "y" "z"``.
    measured_s : float
        Duration of the measurement [s].
    daily_exposure_h : float
        Daily exposure duration T [h].

    Returns
    -------
    dict
        ``a8_m_s2`` = max_axis k a_w (T / 8 h)^(1/2); ``vdv_daily_m_s1_75`` =
        max_axis k VDV (T / T_meas)^(1/4); their dominant axes; the EU
        action/limit status and the ISO caution-zone status, each with its
        source.
    """
    t_exp = check_number(daily_exposure_h, "daily_exposure_h", "h") * 3600.0
    measured_s = check_number(measured_s, "measured_s", "s")
    for what, values, unit in (("rms", rms, "m/s²"), ("vdv", vdv, "m/s^1.75")):
        if not isinstance(values, Mapping) or set(values) != set(HEALTH_FACTORS):
            raise SignalError(f"{what} must map each axis x, y, z to a value [{unit}], got "
                              f"{values!r}")
        for axis, v in values.items():
            check_number(v, f"{what}[{axis!r}]", unit, allow_minimum=True)
    a8 = {a: HEALTH_FACTORS[a] * rms[a] * math.sqrt(t_exp / (8 * 3600.0)) for a in rms}
    vd = {a: HEALTH_FACTORS[a] * vdv[a] * (t_exp / measured_s) ** 0.25 for a in vdv}
    a8_axis = max(a8, key=a8.get)
    vdv_axis = max(vd, key=vd.get)
    a8_v, vdv_v = a8[a8_axis], vd[vdv_axis]
    eu_names = ("below action value", "above action value", "above limit value")
    zone_names = ("below caution zone", "in caution zone", "above caution zone")
    lo8, hi8 = ISO_HGCZ_RMS_8H
    return {
        "location": location,
        "daily_exposure_h": float(daily_exposure_h),
        "measured_s": float(measured_s),
        "k_factors": dict(HEALTH_FACTORS),
        "a8_m_s2": a8_v,
        "a8_axis": a8_axis,
        "vdv_daily_m_s1_75": vdv_v,
        "vdv_axis": vdv_axis,
        "eu_2002_44_ec": {
            "a8": {"action": EU_A8_ACTION, "limit": EU_A8_LIMIT,
                   "status": _band(a8_v, EU_A8_ACTION, EU_A8_LIMIT, eu_names)},
            "vdv": {"action": EU_VDV_ACTION, "limit": EU_VDV_LIMIT,
                    "status": _band(vdv_v, EU_VDV_ACTION, EU_VDV_LIMIT, eu_names)},
            "source": EU_SOURCE,
        },
        "iso2631_1_annex_b": {
            # Comparing A(8) with the 8-h boundaries is eq. (B.1) applied to
            # both: a_w T^(1/2) = const.
            "rms": {"lower_8h": lo8, "upper_8h": hi8,
                    "status": _band(a8_v, lo8, hi8, zone_names)},
            "vdv": {"lower": ISO_HGCZ_VDV[0], "upper": ISO_HGCZ_VDV[1],
                    "status": _band(vdv_v, *ISO_HGCZ_VDV, zone_names)},
            "source": ISO_SOURCE,
        },
        "assumption": "the measured record is representative of the whole daily exposure",
    }
