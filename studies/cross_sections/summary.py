"""The cross-section study side by side: python studies/cross_sections/summary.py

Fixed tubes: the paper study's repetition 0 (studies/paper_tilt_sweep/parts/tilt_0_30, the
same seeds); joint and nested: this folder.  Writes summary.csv and prints a Markdown table.
"""
import csv
import json
from pathlib import Path

HERE = Path(__file__).resolve().parent
FIXED = HERE.parent / "paper_tilt_sweep" / "parts" / "tilt_0_30"


def rows(folder, rep=0):
    path = folder / "results.csv"
    if not path.exists():
        return {}
    out = {}
    for r in csv.DictReader(path.open()):
        if int(r["repetition"]) == rep:
            out[(r["robot"], float(r["nominal_tilt_deg"]))] = r
    return out


def tubes(folder, robot, tilt):
    p = folder / "runs" / f"{robot}_{tilt:g}_0.json"
    if not p.exists():
        return ""
    t = json.loads(p.read_text()).get("tubes_m")
    return " ".join(f"{1e3 * d:.1f}x{1e3 * w:.2f}" for d, w in t) if t else ""


def main():
    modes = {"fixed": rows(FIXED), "joint": rows(HERE / "joint"), "nested": rows(HERE / "nested")}
    keys = sorted(set().union(*modes.values()))
    table = []
    for robot, tilt in keys:
        rec = dict(robot=robot, tilt_deg=tilt)
        for mode, rs in modes.items():
            r = rs.get((robot, tilt))
            ok = r is not None and r["valid"] == "True"
            rec[f"{mode}_energy_J"] = f"{float(r['energy_J']):.1f}" if ok else ""
            rec[f"{mode}_mass_kg"] = f"{float(r['mass_kg']):.2f}" if ok else ""
            rec[f"{mode}_valid_share"] = f"{float(r['valid_share']):.3f}" if r else ""
            rec[f"{mode}_wall_s"] = r["wall_s"] if r else ""
            if mode != "fixed":
                rec[f"{mode}_tubes_mm"] = tubes(HERE / mode, robot, tilt) if r else ""
        table.append(rec)
    with (HERE / "summary.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(table[0]))
        w.writeheader()
        w.writerows(table)
    print("| robot | tilt | E fixed [J] | E joint [J] | E nested [J] | m fixed / joint / nested [kg] "
          "| valid share fixed / joint / nested | tube joint | tube nested [mm] |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in table:
        print(f"| {r['robot']} | {r['tilt_deg']:g} | {r['fixed_energy_J'] or '-'} | "
              f"{r['joint_energy_J'] or '-'} | {r['nested_energy_J'] or '-'} | "
              f"{r['fixed_mass_kg'] or '-'} / {r['joint_mass_kg'] or '-'} / "
              f"{r['nested_mass_kg'] or '-'} | {r['fixed_valid_share'] or '-'} / "
              f"{r['joint_valid_share'] or '-'} / {r['nested_valid_share'] or '-'} | "
              f"{r['joint_tubes_mm'] or '-'} | {r['nested_tubes_mm'] or '-'} |")


if __name__ == "__main__":
    main()
