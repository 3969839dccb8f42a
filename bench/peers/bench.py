"""The peer benchmark: irradiance at Cornell box floor points from our program, Mitsuba 3 and
Radiance at several settings each, timed, against one reference, printed as one table.

Run through run.sh (it makes the virtual environment and builds our binary). Every setting
is in SETTINGS below and printed in the table; nothing else changes a result.

    python bench.py --binary target/release/radiosity [--quick] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import scene as sc

ROOT = Path(__file__).resolve().parents[2]
SCENE = ROOT / "data" / "cornell_box.json"
REFERENCE_FILE = ROOT / "data" / "reference" / "cornell_floor_points.json"

# Radiance: the ambient part without the cache (-aa 0: Monte Carlo at every point), a hard
# reflection limit with a tiny weight cut-off (Russian roulette, -lr < 0 with -lw 1e-3, made
# larger -ad worse and faster here: docs/peers.md); the direct part with jittered source
# subdivision and no shadow-test shortcuts. Each setting adds -ab, -ad, -as and -ds.
RADIANCE_FIXED = ["-aa", "0", "-lw", "1e-6", "-lr", "20", "-dj", "1", "-dt", "0", "-dc", "1"]

SETTINGS = {
    "full": {
        "random_points": 1000,
        "reference_spp": 2 ** 18,
        "mitsuba_spp": [64, 256, 1024, 4096, 16384, 65536],
        # (-ab, -ad, -as, -ds)
        "radiance": [(8, 64, 0, 0.01), (16, 256, 128, 0.01), (16, 1024, 512, 0.001),
                     (16, 4096, 2048, 0.001)],
        # (max_edge mm, --calc-tolerance)
        # 80 and 60 mm bracket our 2% and 1% crossings (added after the run in docs/peers.md,
        # whose supplement measured them separately).
        "ours": [(80.0, 1e-2), (60.0, 1e-2), (40.0, 1e-2), (20.0, 1e-2), (20.0, 2.5e-3),
                 (20.0, 1e-3), (10.0, 2.5e-3)],
    },
    "quick": {
        "random_points": 1000,
        "reference_spp": 2 ** 13,
        "mitsuba_spp": [64, 1024],
        "radiance": [(8, 64, 0, 0.01)],
        "ours": [(40.0, 1e-2)],
    },
}
SEED = 20  # the random floor points (scene.random_points)
PROBE_LIFT = 0.01  # mm: the measured point is this far above the floor (see mitsuba_sets)
PROBE_RADIUS = 0.1  # mm: Mitsuba's probe disk
SAMPLES_PER_PASS = 2 ** 22  # Mitsuba: points x spp per render call (bounds its memory)


# --- the tools -------------------------------------------------------------------------------

class Mitsuba:
    """Mitsuba 3's `path` integrator (unbounded depth, Russian roulette, next-event estimation
    with MIS). The irradiance at a point is read as pi times the radiance leaving a tiny
    white (reflectance 1) diffuse disk there, seen by a `radiancemeter` straight above it:
    L = E / pi for a Lambertian reflector of albedo 1, so the estimate has next-event
    estimation at the point itself. One `batch` sensor holds every point's radiancemeter, so
    one render call evaluates the whole set. The disks (radius PROBE_RADIUS, PROBE_LIFT
    above the floor) are part of the scene: 1,000 of them add 0.03 mm^2 of reflector."""

    name = "Mitsuba 3 path (NEE)"

    def __init__(self, scene, workdir: Path):
        import mitsuba as mi

        variant = os.environ.get("PEERS_MITSUBA_VARIANT", "llvm_ad_rgb")
        mi.set_variant(variant)
        self.mi = mi
        self.variant = variant
        self.shapes = sc.mitsuba_shapes(scene, workdir / "mitsuba")
        self.scenes = {}

    def _scene(self, pts):
        key = tuple(pts)
        if key not in self.scenes:
            mi = self.mi
            T = mi.ScalarTransform4f

            def film(w):
                return {"type": "hdrfilm", "width": w, "height": 1, "pixel_format": "rgb",
                        "rfilter": {"type": "box"}}

            d = {"type": "scene", "integrator": {"type": "path", "max_depth": -1}}
            d.update(self.shapes)
            sensor = {"type": "batch", "film": film(len(pts))}
            for i, (x, z) in enumerate(pts):
                d[f"probe{i:05d}"] = {
                    "type": "disk",
                    "to_world": T().translate([x, PROBE_LIFT, z]).rotate([1, 0, 0], -90)
                    .scale(PROBE_RADIUS),
                    "bsdf": {"type": "diffuse",
                             "reflectance": {"type": "rgb", "value": [1.0, 1.0, 1.0]}}}
                sensor[f"meter{i:05d}"] = {"type": "radiancemeter",
                                           "origin": [x, 5 * PROBE_LIFT, z],
                                           "direction": [0.0, -1.0, 0.0], "film": film(1)}
            d["sensor"] = sensor
            self.scenes[key] = mi.load_dict(d)
        return self.scenes[key]

    def warm_up(self, pts) -> float:
        """Scene load and the JIT compilation of the kernels (cached for the timed runs)."""
        t = time.perf_counter()
        self.run(pts, 4, seed=99)
        return time.perf_counter() - t

    def run(self, pts, spp: int, seed: int):
        mi = self.mi
        t = time.perf_counter()
        scene = self._scene(pts)
        per_pass = max(1, min(spp, SAMPLES_PER_PASS // len(pts)))
        passes = math.ceil(spp / per_pass)
        acc = None
        for k in range(passes):
            n = min(per_pass, spp - k * per_pass)
            img = mi.render(scene, spp=n, seed=(seed << 16) + k).numpy().reshape(-1, 3)
            acc = img * n if acc is None else acc + img * n
        values = [[math.pi * float(c) / spp for c in row] for row in acc]
        return values, time.perf_counter() - t


class Radiance:
    """Radiance's `rtrace -I` (irradiance at a position and normal read from stdin), two
    processes (`-n 2`), on an octree made once by `oconv`; times include rtrace's start."""

    name = "Radiance rtrace -I"

    def __init__(self, scene, workdir: Path):
        import pyradiance

        self.bin = Path(pyradiance.BINPATH)
        workdir.mkdir(parents=True, exist_ok=True)
        rad = workdir / "cornell.rad"
        rad.write_text(sc.radiance_text(scene))
        self.octree = workdir / "cornell.oct"
        with open(self.octree, "wb") as f:
            subprocess.run([str(self.bin / "oconv"), str(rad)], stdout=f, check=True)

    @staticmethod
    def options(setting) -> list[str]:
        ab, ad, ss, ds = setting
        return ["-ab", str(ab), "-ad", str(ad), "-as", str(ss), "-ds", str(ds)]

    def run(self, pts, setting, seed: int):
        rays = "".join(f"{x!r} {PROBE_LIFT!r} {z!r} 0 1 0\n" for x, z in pts).encode()
        args = [str(self.bin / "rtrace"), "-h-", "-I", "-n", "2", *self.options(setting),
                *RADIANCE_FIXED, str(self.octree)]
        t = time.perf_counter()
        out = subprocess.run(args, input=rays, capture_output=True, check=True).stdout
        secs = time.perf_counter() - t
        values = [[float(v) for v in line.split()[:3]] for line in out.decode().splitlines()
                  if line.strip()]
        if len(values) != len(pts):
            raise RuntimeError(f"rtrace returned {len(values)} values for {len(pts)} points")
        return values, secs


class Ours:
    """Our binary: `radiosity solve` of the Cornell box with the set as a `calculations`
    object (mesh, form factors, solve, the point gather, and the default outputs: report,
    PLY, the camera's Gouraud image); the time is the process's wall time."""

    name = "radiosity (ours)"

    def __init__(self, binary: Path, workdir: Path):
        self.binary = binary
        self.workdir = workdir
        workdir.mkdir(parents=True, exist_ok=True)

    def run(self, pts, setting, seed: int):
        max_edge, tolerance = setting
        data = json.loads(SCENE.read_text())
        data["calculations"] = [{"name": "floor", "points": [
            {"position": [x, 0.0, z], "normal": [0.0, 1.0, 0.0]} for x, z in pts]}]
        scene_file = self.workdir / "cornell_points.json"
        scene_file.write_text(json.dumps(data))
        out = self.workdir / "out"
        shutil.rmtree(out, ignore_errors=True)
        args = [str(self.binary), "solve", str(scene_file), "--out", str(out), "-q",
                "--max-edge", str(max_edge), "--calc-tolerance", str(tolerance),
                "--seed", str(seed)]
        t = time.perf_counter()
        subprocess.run(args, check=True, stdout=subprocess.DEVNULL)
        secs = time.perf_counter() - t
        report = json.loads(next(out.glob("*.report.json")).read_text())
        values = [p["irradiance"] for p in report["calculations"][0]["points"]]
        return values, secs


# --- errors and the table --------------------------------------------------------------------

def errors(got, want):
    """RMS and max of the relative error of the Rec. 709 scalar (as examples/calc_points)."""
    rel = [sc.luminance(g) / sc.luminance(w) - 1.0 for g, w in zip(got, want)]
    return math.sqrt(sum(e * e for e in rel) / len(rel)), max(abs(e) for e in rel)


def time_to(runs, target):
    """Time at which RMS reaches `target`: runs sorted by time, log-log interpolation between
    the last run above and the first at or below it; None when no run reaches it."""
    runs = sorted(runs)
    for k, (t, rms) in enumerate(runs):
        if rms <= target:
            if k == 0:
                return ("<=", t)
            t0, r0 = runs[k - 1]
            if r0 <= rms:
                return ("~", t)
            f = math.log(r0 / target) / math.log(r0 / rms)
            return ("~", math.exp(math.log(t0) + f * (math.log(t) - math.log(t0))))
    return None


def fmt_time(x):
    if x is None:
        return "not reached"
    op, t = x
    return f"≤ {t:.2f}" if op == "<=" else f"{t:.2f}"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--binary", type=Path, required=True)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parent / "out")
    args = ap.parse_args()
    mode = "quick" if args.quick else "full"
    cfg = SETTINGS[mode]
    args.out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()

    cornell = sc.load(SCENE)
    clear, near, file_values = sc.reference_sets(REFERENCE_FILE)
    rand = sc.random_points(cfg["random_points"], SEED)
    sets = [("clear", clear), ("near", near), (f"random{len(rand)}", rand)]
    print(f"mode {mode}; machine: {os.cpu_count()} cores, load average at start "
          f"{' '.join(f'{v:.2f}' for v in os.getloadavg())}", flush=True)

    mitsuba = Mitsuba(cornell, args.out)
    radiance = Radiance(cornell, args.out / "radiance")
    ours = Ours(args.binary, args.out / "ours")

    # The reference: Mitsuba at its highest setting, every set, its own seed.
    ref = {}
    for name, pts in sets:
        warm = mitsuba.warm_up(pts)
        values, secs = mitsuba.run(pts, cfg["reference_spp"], seed=1)
        ref[name] = values
        print(f"reference {name}: Mitsuba {cfg['reference_spp']} spp, {secs:.1f} s "
              f"(+ {warm:.1f} s load and JIT warm-up)", flush=True)
    cross = {}
    for name, pts in sets[:2]:
        want = [file_values[p][0] for p in pts]
        bias = sum(sc.luminance(g) / sc.luminance(w) - 1.0 for g, w in zip(ref[name], want))
        cross[name] = (*errors(ref[name], want), bias / len(pts))
    lit = max(clear, key=lambda p: sc.luminance(file_values[p][0]))
    lit_ref = ref["clear"][clear.index(lit)]

    rows = []  # (tool, setting, {set: (secs, rms, max)})

    def measure(tool, label, setting):
        per_set = {}
        for name, pts in sets:
            values, secs = tool.run(pts, setting, seed=2)
            rms, mx = errors(values, ref[name])
            per_set[name] = (secs, rms, mx)
            if name == "clear":
                lit_value = values[clear.index(lit)]
        rows.append((tool.name, label, per_set, lit_value))
        cells = " ".join(f"{n} {s:.2f} s {100 * r:.2f}%" for n, (s, r, _) in per_set.items())
        print(f"  {tool.name} | {label}: {cells}", flush=True)

    for spp in cfg["mitsuba_spp"]:
        measure(mitsuba, f"{spp} spp", spp)
    for setting in cfg["radiance"]:
        measure(radiance, " ".join(Radiance.options(setting)), setting)
    for setting in cfg["ours"]:
        measure(ours, f"--max-edge {setting[0]:g} --calc-tolerance {setting[1]:g}", setting)

    names = [n for n, _ in sets]
    lines = []
    lines.append(f"Reference: Mitsuba 3 ({mitsuba.variant}) path tracer, "
                 f"{cfg['reference_spp']} spp per point. Cross-check against "
                 f"{REFERENCE_FILE.relative_to(ROOT)} ({json.loads(REFERENCE_FILE.read_text())['walks']}"
                 f" walks per point, our path tracer): RMS {100 * cross['clear'][0]:.3f}% "
                 f"(max {100 * cross['clear'][1]:.2f}%, mean {100 * cross['clear'][2]:+.3f}%) on the "
                 f"{len(clear)} clear points, RMS {100 * cross['near'][0]:.3f}% (max "
                 f"{100 * cross['near'][1]:.2f}%, mean {100 * cross['near'][2]:+.3f}%) on the "
                 f"{len(near)} near points.")
    fv = file_values[lit][0]
    lines.append(f"Fully lit point {lit}: file {sc.luminance(fv):.4f}, Mitsuba reference "
                 f"{sc.luminance(lit_ref):.4f} W/m^2 (Rec. 709 scalar).")
    lines.append(f"Radiance fixed options: {' '.join(RADIANCE_FIXED)} -n 2 -I. Points "
                 f"{PROBE_LIFT} mm above the floor for the peers (Mitsuba's probe disk: radius "
                 f"{PROBE_RADIUS} mm), on the floor for ours. Random points: "
                 f"{len(rand)} uniform over the floor outside the blocks, >= {sc.MARGIN} mm "
                 f"from blocks and walls, seed {SEED}.")
    lines.append("")
    head = "| tool | setting | " + " | ".join(
        f"{n} time (s) | {n} RMS | {n} max" for n in names) + " | lit point (W/m^2) |"
    lines.append(head)
    lines.append("|" + "---|" * (3 + 3 * len(names)))
    for tool, label, per_set, lit_value in rows:
        cells = " | ".join(f"{per_set[n][0]:.2f} | {100 * per_set[n][1]:.2f}% | "
                           f"{100 * per_set[n][2]:.2f}%" for n in names)
        lines.append(f"| {tool} | {label} | {cells} | {sc.luminance(lit_value):.4f} |")
    for target in (0.02, 0.01):
        for tool in dict.fromkeys(r[0] for r in rows):
            cells = []
            for n in names:
                runs = [(r[2][n][0], r[2][n][1]) for r in rows if r[0] == tool]
                cells += [fmt_time(time_to(runs, target)), "", ""]
            lines.append(f"| {tool} | time (s) to {100 * target:.0f}% RMS | "
                         + " | ".join(cells) + " | |")
    table = "\n".join(lines)
    print()
    print(table)
    print(f"\nbench wall time {time.perf_counter() - started:.0f} s")
    (args.out / f"table-{mode}.md").write_text(table + "\n")
    (args.out / f"results-{mode}.json").write_text(json.dumps({
        "mode": mode, "settings": cfg, "radiance_fixed": RADIANCE_FIXED,
        "reference": ref, "cross_check": cross,
        "rows": [{"tool": t, "setting": s, "per_set": p} for t, s, p, _ in rows],
        "points": {n: p for n, p in sets}}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
