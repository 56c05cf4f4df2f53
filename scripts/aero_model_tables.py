"""The coefficient tables of rigs/aero/wind_tunnel_model.yaml from the estimates in its
header, so that every number in them can be traced (and checked: ``--check``).

Usage::

    python scripts/aero_model_tables.py --check   # exit 1 unless the file's tables are these
    python scripts/aero_model_tables.py           # print the tables as the file lays them out
    python scripts/aero_model_tables.py --write   # write them into the file (rows only)

Every constant below comes from the header of that file, which says where it comes from
(the model's geometry in rigs/wind_tunnel_8w.yaml ``body.capsules_P``, handbook methods,
flat-plate and typical values); the reference area, chord, span and moment reference point
are read from the file itself.  The file is the source of truth of the harness; this
script only says how its tables were made.
"""

import argparse
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from wdpr_hil.config.aero import load_aero_model  # noqa: E402
from wdpr_hil.model.aero_loads import COEFFICIENT_NAMES  # noqa: E402

MODEL_FILE = ROOT / "rigs" / "aero" / "wind_tunnel_model.yaml"
DECIMALS = 4   # the file's tables are rounded to 4 decimals

# --- the header's estimates (names as there) ---
TAIL_CHORD_M = 0.04            # 4 mm thick tail as a 10 % section
TAIL_SPAN_M = 0.156            # body.capsules_P: the tail capsule, y from -0.078 to +0.078
TAIL_X_M = -0.208              # body.capsules_P: the tail capsule's x
TAIL_EFFICIENCY = 0.9          # eta, the tail in the wing's wake (typical value)
STALL_ALPHA_DEG = 14.0         # stall angle of a low-aspect-ratio flat wing (estimate)
STALL_BLEND_PER_RAD = 40.0     # M of the sigmoid blend (Beard & McLain 2012, sec. 4.2)
PLATE_NORMAL_FORCE = 1.17      # C_N of a plate of aspect ratio 2 normal to the flow (Hoerner)
SKIN_FRICTION = 0.005          # C_f between laminar 0.004 and turbulent 0.0049 (estimate)
FORM_FACTOR = 1.2              # of 10-12.5 % sections (typical value)
WETTED_AREA_M2 = 0.0616        # wing, tail and fuselage capsules' surface
OSWALD = 0.8                   # e, typical value
CROSS_FLOW_DRAG = 1.2          # C_Dc of a circular cylinder across the flow (Hoerner)
FUSELAGE_LENGTH_M, FUSELAGE_DIAMETER_M = 0.45, 0.02   # body.capsules_P
FUSELAGE_CENTRE_X_M = 0.0
MUNK_K2_MINUS_K1 = 0.990 - 0.0052   # Lamb's k2 - k1 of a prolate spheroid of fineness 23.5
FUSELAGE_VOLUME_M3 = 1.456e-4  # the fuselage capsule
STALLED_CP_SHIFT = 0.25        # the stalled wing's centre of pressure: c/4 -> c/2 (in c)


def coefficient_tables(model):
    """(6, na, nb) C_L, C_D, C_Y, C_l, C_m, C_n on ``model``'s grids (an AeroModel)."""
    S, c, b = model.area_m2, model.chord_m, model.span_m
    x_R = model.p_PR[0]
    A = b * b / S
    a_w = 2 * math.pi * A / (2 + math.sqrt(A * A + 4))     # Helmbold / DATCOM
    S_t = TAIL_CHORD_M * TAIL_SPAN_M
    A_t = TAIL_SPAN_M ** 2 / S_t
    a_t = 2 * math.pi * A_t / (2 + math.sqrt(A_t * A_t + 4))
    downwash = 2 * a_w / (math.pi * A)
    l_t = x_R - TAIL_X_M
    V_H = S_t * l_t / (S * c)
    a = a_w + TAIL_EFFICIENCY * (S_t / S) * a_t * (1 - downwash)
    k = 1 / (math.pi * OSWALD * A)
    C_D0 = SKIN_FRICTION * FORM_FACTOR * WETTED_AREA_M2 / S
    K_c = CROSS_FLOW_DRAG * FUSELAGE_LENGTH_M * FUSELAGE_DIAMETER_M / S
    munk = MUNK_K2_MINUS_K1 * FUSELAGE_VOLUME_M3 / S
    tail_m = TAIL_EFFICIENCY * V_H * a_t * (1 - downwash)
    arm = x_R - FUSELAGE_CENTRE_X_M   # from the cross-flow's point to R, m (along -x)
    al, be = np.meshgrid(model.alpha_rad, model.beta_rad, indexing="ij")
    ca, sa, cb, sb = np.cos(al), np.sin(al), np.cos(be), np.sin(be)
    sigma = 1 / (1 + np.exp(-STALL_BLEND_PER_RAD * (np.abs(al) - math.radians(STALL_ALPHA_DEG))))
    C_N = PLATE_NORMAL_FORCE * sa
    cos2b = cb * cb
    # wing + tail in the x-z plane
    C_L = cos2b * ((1 - sigma) * a * al + sigma * C_N * ca)
    C_D = C_D0 + cos2b * ((1 - sigma) * k * (a * al) ** 2 + sigma * C_N * sa)
    # fuselage cross-flow, a force in body axes per q S: -K_c |(v, w)| (0, v, w)
    v, w = sb, sa * cb
    cross = np.sqrt(v * v + w * w)
    f_y, f_z = -K_c * cross * v, -K_c * cross * w
    # into wind axes: C_D = -x_A . f, C_Y = y_A . f, C_L = -z_A . f
    C_D = C_D - (sb * f_y + sa * cb * f_z)
    C_Y = cb * f_y - sa * sb * f_z
    C_L = C_L - ca * f_z
    C_l = np.zeros_like(al)
    # moments about R: Munk, tail, stalled wing, the cross-flow at arm x_R behind R
    C_m = (munk / c * np.sin(2 * al) * cos2b - tail_m * al * cos2b
           - STALLED_CP_SHIFT * sigma * C_N * cos2b + arm * f_z / c)
    C_n = -munk / b * ca * np.sin(2 * be) - arm * f_y / b
    tables = {"C_L": C_L, "C_D": C_D, "C_Y": C_Y, "C_l": C_l, "C_m": C_m, "C_n": C_n}
    return np.stack([tables[name] for name in COEFFICIENT_NAMES])


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true",
                        help="compare with the file's tables (exit 1 if they differ)")
    parser.add_argument("--write", action="store_true",
                        help="write the tables' rows into the file (comments kept)")
    args = parser.parse_args(argv)
    model = load_aero_model(MODEL_FILE)
    tables = np.round(coefficient_tables(model), DECIMALS) + 0.0   # no -0.0
    if args.check:
        worst = np.max(np.abs(tables - model.coefficients))
        print(f"largest difference from {MODEL_FILE.name}'s tables: {worst:.1e}")
        return 0 if worst <= 1e-12 else 1
    rows = {name: table_rows(table, np.degrees(model.alpha_rad))
            for name, table in zip(COEFFICIENT_NAMES, tables)}
    if args.write:
        MODEL_FILE.write_text(with_rows(MODEL_FILE.read_text(), rows))
        return 0
    for name in COEFFICIENT_NAMES:
        print(f"  {name}:", *rows[name], sep="\n")
    return 0


def table_rows(table, alphas_deg):
    """The YAML lines of one table: a row per alpha, its angle in a comment."""
    return [f"    - [{', '.join(f'{v:7.4f}' for v in row)}]  # alpha {alpha:+.0f}"
            for alpha, row in zip(alphas_deg, table)]


def with_rows(text, rows):
    """``text`` (the model file) with the rows under each ``  NAME:`` of ``rows``
    replaced."""
    lines, out, skipping = text.splitlines(), [], False
    for line in lines:
        if skipping and line.startswith("    - ["):
            continue
        skipping = False
        out.append(line)
        name = line.strip().rstrip(":")
        if line.startswith("  ") and not line.startswith("   ") and name in rows:
            out.extend(rows[name])
            skipping = True
    return "\n".join(out) + "\n"


if __name__ == "__main__":
    sys.exit(main())
