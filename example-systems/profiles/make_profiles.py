"""Writes the example surface profiles (the CSV format of `piston_profile` / `bore_profile`).

- `worn_bore.csv`: a 2D worn bore of the reference pump's bushing (l_F = 34.1 mm), like the
  thesis' (§4.3): material worn away towards both ends of the bushing, deepest at the chamber
  end where the piston's chamber end leans (around 90°) and at the case end where its other
  end leans (around 270°), 5 µm deep at the edges, tapering out over 6 mm; traces every 30°.
- `barrel_piston.csv`: a 1D barrel-shaped piston over its gap surface (l_KG = 51.62 mm from the
  flat end): full in the middle, 2 µm smaller in radius at both ends (parabolic).

Run: python3 make_profiles.py (writes next to this script).
"""

import math
from pathlib import Path

HERE = Path(__file__).parent
L_F, L_KG = 34.1e-3, 51.62e-3


def worn_depth(z: float, angle_deg: float) -> float:
    taper, depth = 6e-3, 5e-6
    lean = lambda centre: 0.4 + 0.6 * 0.5 * (1 + math.cos(math.radians(angle_deg - centre)))
    chamber = max(0.0, 1 - z / taper) ** 2 * lean(90.0)
    case = max(0.0, 1 - (L_F - z) / taper) ** 2 * lean(270.0)
    return depth * (chamber + case)


def main() -> None:
    zs = [L_F * k / 72 for k in range(73)]
    lines = [
        "# worn bore: deviation of the bore radius from nominal (positive: material worn away, opening the gap)",
        "# z from the bushing's chamber end; traces every 30 degrees",
        "z_m,angle_deg,deviation_m",
    ]
    for angle in range(0, 360, 30):
        lines += [f"{z:.6e},{angle},{worn_depth(z, angle):.4e}" for z in zs]
    (HERE / "worn_bore.csv").write_text("\n".join(lines) + "\n")

    zs = [L_KG * k / 96 for k in range(97)]
    lines = [
        "# barrel-shaped piston: material missing from the nominal radius, z from the flat end",
        "z_m,deviation_m",
    ]
    lines += [f"{z:.6e},{2e-6 * ((z - L_KG / 2) / (L_KG / 2)) ** 2:.4e}" for z in zs]
    (HERE / "barrel_piston.csv").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
