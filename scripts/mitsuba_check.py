#!/usr/bin/env python3
"""Compare tricut's exact reference with Mitsuba 3's volumetric path tracer (docs/validation.md).

For each scene and each index of refraction asked for, this script

  1. writes a variant of the scene (image size, spp, eta, absolute paths) into the output
     directory and exports it with `tricut export --mitsuba`;
  2. renders the variant with tricut (`--method reference`);
  3. renders a coverage mask of the same view with tricut (translucent shapes become emitters
     of radiance (1, 0, 0), emitter shapes (0, 0, 1), everything else black, no other light),
     so a pixel's red value is the fraction of it that sees a translucent object;
  4. renders the exported XML with Mitsuba (variant scalar_rgb, integrator volpath) in K
     batches of independent seeds, so the spread of the batch means gives Mitsuba's Monte Carlo
     standard error;
  5. optionally renders a second Mitsuba scene in which the translucent shapes are black and
     opaque: tricut's translucent objects cast shadows but light nothing around them, so the
     rest of the image is compared with this twin as well;
  6. writes results.md and results.json: per channel, the mean radiance over the translucent
     pixels and over the rest, tricut / Mitsuba, with the standard error of the ratio.

Mitsuba is optional and not a dependency of tricut's build or CI. Install it in a virtual
environment:  python3 -m venv venv && venv/bin/pip install mitsuba numpy

`--self-test` checks the parts that need neither Mitsuba nor numpy (TOML writing, the mask,
the statistics) on tiny synthetic inputs.
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

try:
    import tomllib
except ImportError:  # Python < 3.11
    tomllib = None

CHANNELS = ("R", "G", "B")
# A pixel is "translucent" when at least this fraction of its mask samples saw a translucent
# surface, and "rest" when at most 1 - this did (and none saw an emitter). Mask values are
# multiples of 1/spp, so anything between the two is a silhouette pixel, left out of both.
FULL = 1.0 - 1e-4


class CheckError(Exception):
    """A problem the user can fix; printed as one line, exit code 1."""


# --------------------------------------------------------------------------------------------
# TOML: just enough of a writer for the scenes tricut reads (tables, arrays of tables, inline
# tables, arrays, strings, numbers, booleans).


def _toml_key(k: str) -> str:
    if k and all(c.isalnum() or c in "_-" for c in k):
        return k
    return _toml_value(k)


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise CheckError(f"cannot write the non-finite number {v} to TOML")
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_toml_key(k)} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise CheckError(f"cannot write {type(v).__name__} to TOML")


def toml_dumps(data: dict) -> str:
    """Top-level scalars first, then [tables], then [[arrays of tables]]."""
    out = []
    tables, arrays = [], []
    for k, v in data.items():
        if isinstance(v, dict):
            tables.append((k, v))
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            arrays.append((k, v))
        else:
            out.append(f"{_toml_key(k)} = {_toml_value(v)}")
    for k, v in tables:
        out.append(f"\n[{_toml_key(k)}]")
        out.extend(f"{_toml_key(a)} = {_toml_value(b)}" for a, b in v.items())
    for k, rows in arrays:
        for row in rows:
            out.append(f"\n[[{_toml_key(k)}]]")
            out.extend(f"{_toml_key(a)} = {_toml_value(b)}" for a, b in row.items())
    return "\n".join(out).lstrip("\n") + "\n"


def load_toml(path: Path) -> dict:
    if tomllib is None:
        raise CheckError("Python 3.11 or newer is needed (tomllib reads the scene files)")
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except OSError as e:
        raise CheckError(f"{path}: cannot read: {e.strerror}") from e
    except tomllib.TOMLDecodeError as e:
        raise CheckError(f"{path}: not valid TOML: {e}") from e


# --------------------------------------------------------------------------------------------
# Scene variants.

GEOMETRY_PATH_KEYS = ("mesh", "obj")


def scene_variant(scene: dict, scene_dir: Path, *, eta=None, width=None, height=None, spp=None):
    """A copy of `scene` with file paths made absolute (the copy is written elsewhere), and the
    image size, spp and every translucent material's eta replaced when given."""
    s = copy.deepcopy(scene)
    for shape in s.get("shapes", []):
        for k in GEOMETRY_PATH_KEYS:
            if k in shape and not os.path.isabs(shape[k]):
                shape[k] = str((scene_dir / shape[k]).resolve())
    for light in s.get("lights", []):
        if "map" in light and not os.path.isabs(light["map"]):
            light["map"] = str((scene_dir / light["map"]).resolve())
    render = s.setdefault("render", {})
    for k, v in (("width", width), ("height", height), ("spp", spp)):
        if v is not None:
            render[k] = v
    if eta is not None:
        for m in s.get("materials", []):
            if m.get("type") == "translucent":
                m["eta"] = float(eta)
    return s


def translucent_names(scene: dict) -> list:
    return [m["name"] for m in scene.get("materials", []) if m.get("type") == "translucent"]


def mask_scene(scene: dict, spp: int) -> dict:
    """The coverage-mask twin of `scene`: translucent materials emit (1, 0, 0), emitters
    (0, 0, 1), diffuse surfaces are black, lights are removed, so the background is black and
    no light reaches the camera but straight from a translucent or emitter surface."""
    s = copy.deepcopy(scene)
    mats = []
    for m in s.get("materials", []):
        kind = m.get("type")
        if kind == "translucent":
            mats.append({"name": m["name"], "type": "emitter", "radiance": [1.0, 0.0, 0.0]})
        elif kind == "emitter":
            mats.append({"name": m["name"], "type": "emitter", "radiance": [0.0, 0.0, 1.0]})
        else:
            mats.append({"name": m["name"], "type": "diffuse", "albedo": [0.0, 0.0, 0.0]})
    s["materials"] = mats
    s.pop("lights", None)
    s.pop("irradiance", None)
    s["render"] = dict(s.get("render", {}), spp=spp)
    s["vpls"] = {"count": 16, "bounces": 0}
    s["method"] = {"name": "reference"}
    return s


def black_twin_scene(scene: dict) -> dict:
    """`scene` with every translucent material replaced by an opaque black diffuse one: what
    tricut's transport sees of a translucent object from outside (a shadow, no light)."""
    s = copy.deepcopy(scene)
    s["materials"] = [
        {"name": m["name"], "type": "diffuse", "albedo": [0.0, 0.0, 0.0]}
        if m.get("type") == "translucent"
        else m
        for m in s.get("materials", [])
    ]
    return s


# --------------------------------------------------------------------------------------------
# Images are flat row-major lists of floats, 3 per pixel (R, G, B).


def classify(mask: list, n_pixels: int):
    """Pixel indices (translucent, rest, silhouette_or_emitter) from a coverage-mask image."""
    if len(mask) != 3 * n_pixels:
        raise CheckError(f"mask has {len(mask)} values, expected {3 * n_pixels}")
    trans, rest, other = [], [], []
    for i in range(n_pixels):
        r, b = mask[3 * i], mask[3 * i + 2]
        if r >= FULL and b <= 1.0 - FULL:
            trans.append(i)
        elif r <= 1.0 - FULL and b <= 1.0 - FULL:
            rest.append(i)
        else:
            other.append(i)
    return trans, rest, other


def region_mean(img: list, pixels: list) -> list:
    """Per-channel mean of `img` over `pixels` (NaN for an empty region)."""
    if not pixels:
        return [math.nan] * 3
    sums = [0.0, 0.0, 0.0]
    for i in pixels:
        for c in range(3):
            sums[c] += img[3 * i + c]
    return [s / len(pixels) for s in sums]


def mean_and_stderr(values: list):
    """Mean of independent estimates and the standard error of that mean (NaN with one)."""
    n = len(values)
    m = sum(values) / n
    if n < 2:
        return m, math.nan
    var = sum((v - m) ** 2 for v in values) / (n - 1)
    return m, math.sqrt(var / n)


def median_pixel_ratio(a: list, b: list, pixels: list) -> list:
    """Per channel, the median over `pixels` of a / b pixel by pixel (pixels where b is 0 are
    skipped; None when none is left). Insensitive to a few fireflies, unlike the mean."""
    out = []
    for c in range(3):
        r = sorted(a[3 * i + c] / b[3 * i + c] for i in pixels if b[3 * i + c] > 0.0)
        if not r:
            out.append(None)
        else:
            n = len(r)
            out.append(r[n // 2] if n % 2 else 0.5 * (r[n // 2 - 1] + r[n // 2]))
    return out


def ratio(num: float, den: float, den_se: float, num_se: float = 0.0):
    """num / den and its standard error to first order (independent errors)."""
    if den == 0.0 or math.isnan(den):
        return math.nan, math.nan
    r = num / den
    rel = math.hypot(den_se / den, num_se / num if num else 0.0)
    return r, abs(r) * rel


def region_stats(tricut_imgs: list, mitsuba_batches: list, pixels: list) -> dict:
    """Per channel: tricut's mean (over its renders), Mitsuba's mean of batch means and their
    standard errors, and the ratio tricut / Mitsuba with its standard error."""
    t_means = [region_mean(img, pixels) for img in tricut_imgs]
    m_means = [region_mean(img, pixels) for img in mitsuba_batches]
    out = {}
    for c, name in enumerate(CHANNELS):
        t, t_se = mean_and_stderr([m[c] for m in t_means])
        m, m_se = mean_and_stderr([b[c] for b in m_means])
        r, r_se = ratio(t, m, m_se, 0.0 if math.isnan(t_se) else t_se)
        out[name] = {
            "tricut": t,
            "tricut_stderr": None if math.isnan(t_se) else t_se,
            "mitsuba": m,
            "mitsuba_stderr": None if math.isnan(m_se) else m_se,
            "ratio": None if math.isnan(r) else r,
            "ratio_stderr": None if math.isnan(r_se) else r_se,
        }
    return out


def fmt_ratio(ch: dict) -> str:
    if ch["ratio"] is None:
        return "–"
    if ch["ratio_stderr"] is None:
        return f"{ch['ratio']:.3f}"
    se = ch["ratio_stderr"]
    return f"{ch['ratio']:.3f} ± {se:.3f}" if se >= 0.0005 else f"{ch['ratio']:.3f} ± {se:.0e}"


def markdown_table(rows: list) -> str:
    has_twin = any(r.get("rest_vs_black_twin") for r in rows)
    head = ["scene", "η", "Mitsuba", "translucent px", "translucent R", "G", "B", "rest px", "rest R", "G", "B"]
    if has_twin:
        head += ["rest vs black twin R", "G", "B"]
    lines = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    for r in rows:
        cells = [r["scene"], f"{r['eta']:g}", r.get("mitsuba_integrator", "volpath"), str(r["pixels"]["translucent"])]
        cells += [fmt_ratio(r["translucent"][c]) for c in CHANNELS]
        cells += [str(r["pixels"]["rest"])]
        cells += [fmt_ratio(r["rest"][c]) for c in CHANNELS]
        if has_twin:
            twin = r.get("rest_vs_black_twin")
            cells += [fmt_ratio(twin[c]) if twin else "–" for c in CHANNELS]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------------------------
# Running the renderers.


def import_mitsuba():
    try:
        import mitsuba as mi  # noqa: F401
        import numpy as np  # noqa: F401
    except ImportError as e:
        raise CheckError(
            f"{e.name or 'mitsuba'} is not installed for {sys.executable}. Mitsuba 3 is an optional "
            "tool of this check, not a dependency of tricut; install it in a virtual environment "
            "(python3 -m venv venv && venv/bin/pip install mitsuba numpy) and run this script "
            "with venv/bin/python"
        ) from e
    mi.set_variant("scalar_rgb")
    return mi, np


def run(cmd: list, what: str):
    t0 = time.monotonic()
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        msg = (p.stderr.strip() or p.stdout.strip()).splitlines()
        raise CheckError(f"{what} failed (exit {p.returncode}): {' '.join(cmd)}: {msg[-1] if msg else ''}")
    return time.monotonic() - t0, p


def read_rgb(mi, np, path: Path, width: int, height: int) -> list:
    """The R, G, B channels of an EXR (tricut's has more layers) as a flat list."""
    bmp = mi.Bitmap(str(path))
    arr = np.array(bmp, dtype=np.float64)
    names = [f.name for f in bmp.struct_()]
    if arr.ndim == 2:
        arr = arr[:, :, None]
    parts = {n.split(".")[-1]: arr[:, :, i] for i, n in enumerate(names)}
    if not all(k in parts for k in CHANNELS):
        raise CheckError(f"{path}: no R, G, B channels (found {sorted(parts)})")
    rgb = np.stack([parts[k] for k in CHANNELS], axis=-1)
    if rgb.shape != (height, width, 3):
        raise CheckError(f"{path}: {rgb.shape[1]}x{rgb.shape[0]} pixels, expected {width}x{height}")
    if not np.all(np.isfinite(rgb)):
        raise CheckError(f"{path}: a non-finite pixel")
    return rgb.reshape(-1).tolist()


def mitsuba_batches(mi, np, xml: Path, spp: int, batches: int, out_prefix: Path, integrator: str):
    """Renders `xml` `batches` times with seeds 0.. and spp/batches samples each, with the
    XML's own integrator (`volpath`) or another one of unbounded depth; returns the images as
    flat lists, their mean written as out_prefix.exr, and the seconds taken."""
    t0 = time.monotonic()
    scene = mi.load_file(str(xml))
    integ = scene.integrator()
    if integrator != "volpath":
        integ = mi.load_dict({"type": integrator, "max_depth": -1})
    per = max(1, spp // batches)
    imgs = []
    for k in range(batches):
        img = np.array(mi.render(scene, integrator=integ, seed=k, spp=per), dtype=np.float64)
        if not np.all(np.isfinite(img)):
            raise CheckError(f"{xml}: Mitsuba returned a non-finite pixel (batch {k})")
        imgs.append(img)
    mean = sum(imgs) / len(imgs)
    mi.Bitmap(mean.astype(np.float32)).write(str(out_prefix.with_suffix(".exr")))
    return [i[:, :, :3].reshape(-1).tolist() for i in imgs], time.monotonic() - t0


def check_one(args, mi, np, scene_path: Path, eta: float) -> dict:
    scene = load_toml(scene_path)
    if not translucent_names(scene):
        raise CheckError(f"{scene_path}: no translucent material: nothing to check")
    point_like = [l.get("type") for l in scene.get("lights", []) if l.get("type") in ("point", "spot", "directional")]
    if point_like:
        print(
            f"warning: {scene_path}: {', '.join(point_like)} light(s): Mitsuba cannot reach them "
            "through a smooth dielectric, so the translucent pixels will differ at eta > 1",
            file=sys.stderr,
        )
    base = scene_variant(
        scene, scene_path.parent.resolve(), eta=eta, width=args.width, height=args.height, spp=args.tricut_spp
    )
    width = base["render"].get("width", 256)
    height = base["render"].get("height", 256)
    tag = f"{scene_path.stem}-eta{eta:g}"
    work = args.out / tag
    if work.exists():
        shutil.rmtree(work)
    work.mkdir(parents=True)
    tricut = args.tricut

    def write(name: str, data: dict) -> Path:
        p = work / name
        p.write_text(toml_dumps(data))
        return p

    variant = write("scene.toml", base)
    print(f"[{tag}] export, tricut reference, mask", file=sys.stderr)
    run([tricut, "export", "--mitsuba", str(variant), "-o", str(work / "scene.xml")], "tricut export")
    tricut_imgs, tricut_secs = [], 0.0
    for k in range(args.tricut_seeds):
        exr = work / f"tricut-seed{k + 1}.exr"
        cmd = [tricut, "render", str(variant), "-o", str(exr), "--method", "reference", "-q", "--seed", str(k + 1)]
        cmd += ["--stats", str(work / f"tricut-seed{k + 1}.stats.json")]
        if args.vpls:
            cmd += ["--vpls", str(args.vpls)]
        if args.irradiance_points:
            cmd += ["--irradiance-points", str(args.irradiance_points)]
        secs, _ = run(cmd, "tricut render")
        tricut_secs += secs
        tricut_imgs.append(read_rgb(mi, np, exr, width, height))
    mask_path = write("mask.toml", mask_scene(base, args.mask_spp))
    run([tricut, "render", str(mask_path), "-o", str(work / "mask.exr"), "-q"], "tricut mask render")
    mask = read_rgb(mi, np, work / "mask.exr", width, height)
    trans, rest, other = classify(mask, width * height)
    if not trans:
        raise CheckError(f"{scene_path}: no pixel is fully covered by a translucent object at {width}x{height}")

    print(f"[{tag}] mitsuba {args.spp} spp in {args.batches} batches", file=sys.stderr)
    m_imgs, m_secs = mitsuba_batches(
        mi, np, work / "scene.xml", args.spp, args.batches, work / "mitsuba", args.integrator
    )
    row = {
        "scene": scene_path.stem,
        "file": str(scene_path),
        "eta": eta,
        "width": width,
        "height": height,
        "tricut_spp": base["render"].get("spp", 4),
        "tricut_seeds": args.tricut_seeds,
        "mitsuba_spp": (args.spp // args.batches) * args.batches,
        "mitsuba_batches": args.batches,
        "mitsuba_integrator": args.integrator,
        "pixels": {"translucent": len(trans), "rest": len(rest), "excluded": len(other)},
        "translucent": region_stats(tricut_imgs, m_imgs, trans),
        "rest": region_stats(tricut_imgs, m_imgs, rest),
        "seconds": {"tricut": round(tricut_secs, 1), "mitsuba": round(m_secs, 1)},
    }
    m_mean = [sum(v) / len(v) for v in zip(*m_imgs)]
    row["translucent_median_pixel_ratio"] = dict(zip(CHANNELS, median_pixel_ratio(tricut_imgs[0], m_mean, trans)))
    if args.black_twin:
        twin = write("black-twin.toml", black_twin_scene(base))
        run([tricut, "export", "--mitsuba", str(twin), "-o", str(work / "black-twin.xml")], "tricut export")
        print(f"[{tag}] mitsuba black twin", file=sys.stderr)
        b_imgs, b_secs = mitsuba_batches(
            mi, np, work / "black-twin.xml", args.spp, args.batches, work / "black-twin", args.integrator
        )
        row["rest_vs_black_twin"] = region_stats(tricut_imgs, b_imgs, rest)
        row["seconds"]["mitsuba_black_twin"] = round(b_secs, 1)
    return row


# --------------------------------------------------------------------------------------------
# The self-test: the pure pieces on synthetic data, no Mitsuba or numpy.


def self_test() -> None:
    # TOML round trip of a scene-shaped table.
    scene = {
        "render": {"width": 4, "height": 2, "spp": 1},
        "camera": {"eye": [0.0, 1.0, 2.5], "target": [0, 0, 0]},
        "materials": [
            {"name": "milk", "type": "translucent", "preset": "skimmilk", "eta": 1.3},
            {"name": "lamp", "type": "emitter", "radiance": [1.0, 2.0, 3.0]},
            {"name": "floor", "type": "diffuse", "albedo": [0.5, 0.5, 0.5]},
        ],
        "shapes": [
            {"mesh": "../meshes/bunny.obj", "material": "milk"},
            {"quad": {"center": [0.0, 0.0, 0.0], "size": [2.0, 2.0]}, "material": "floor"},
        ],
        "lights": [{"type": "environment", "radiance": [0.1, 0.1, 0.1]}],
    }
    if tomllib is not None:
        assert tomllib.loads(toml_dumps(scene)) == scene, "TOML round trip"
    v = scene_variant(scene, Path("/scenes/validation"), eta=1.0, width=8)
    assert v["materials"][0]["eta"] == 1.0 and v["render"]["width"] == 8 and v["render"]["height"] == 2
    assert v["shapes"][0]["mesh"] == str(Path("/scenes/meshes/bunny.obj").resolve())
    assert scene["materials"][0]["eta"] == 1.3, "the variant must not change its source"
    m = mask_scene(scene, 16)
    assert [x["type"] for x in m["materials"]] == ["emitter", "emitter", "diffuse"]
    assert "lights" not in m and m["render"]["spp"] == 16
    assert black_twin_scene(scene)["materials"][0] == {"name": "milk", "type": "diffuse", "albedo": [0.0, 0.0, 0.0]}

    # A 4 x 2 mask: translucent, silhouette (half covered), rest, an emitter pixel; then rest.
    mask = [1, 0, 0, 0.5, 0, 0, 0, 0, 0, 0, 0, 1] + [1, 0, 0] + [0, 0, 0] * 3
    trans, rest, other = classify([float(x) for x in mask], 8)
    assert (trans, rest, other) == ([0, 4], [2, 5, 6, 7], [1, 3]), (trans, rest, other)

    # Region means and ratios: tricut is twice Mitsuba on translucent pixels, equal elsewhere.
    def image(trans_value, rest_value):
        img = []
        for i in range(8):
            val = trans_value if i in trans else rest_value
            img += [val, 2 * val, 3 * val]
        return img

    batches = [image(1.0 + d, 4.0 + d) for d in (-0.1, 0.1, -0.1, 0.1)]
    stats = region_stats([image(2.0, 4.0)], batches, trans)
    for c, k in enumerate(CHANNELS):
        assert abs(stats[k]["mitsuba"] - (c + 1)) < 1e-12
        assert abs(stats[k]["ratio"] - 2.0) < 1e-12
        # Batch means ±0.1·(c+1): sample sd = 0.1·(c+1)·sqrt(4/3), standard error sd/2.
        se = 0.1 * (c + 1) * math.sqrt(4.0 / 3.0) / 2.0
        assert abs(stats[k]["mitsuba_stderr"] - se) < 1e-12
        assert abs(stats[k]["ratio_stderr"] - 2.0 * se / (c + 1)) < 1e-12
    rest_stats = region_stats([image(2.0, 4.0)], batches, rest)
    assert all(abs(rest_stats[k]["ratio"] - 1.0) < 1e-12 for k in CHANNELS)
    assert region_stats([image(2.0, 4.0)], batches, [])["R"]["ratio"] is None
    # Medians: pixels 0 and 4 have ratios 2 and 4 (median 3); a zero denominator is skipped.
    a, b = image(2.0, 4.0), image(1.0, 1.0)
    b[12:15] = [0.5, 1.0, 1.5]
    assert median_pixel_ratio(a, b, trans) == [3.0, 3.0, 3.0]
    assert median_pixel_ratio(a, [0.0] * 24, trans) == [None, None, None]

    row = {
        "scene": "s",
        "eta": 1.3,
        "pixels": {"translucent": 2, "rest": 4, "excluded": 2},
        "translucent": stats,
        "rest": rest_stats,
    }
    table = markdown_table([row])
    assert "| s | 1.3 | volpath | 2 | 2.000 ± 0." in table, table
    json.dumps(row, allow_nan=False)
    print("mitsuba_check self-test: ok")


# --------------------------------------------------------------------------------------------


def parse_args(argv):
    p = argparse.ArgumentParser(
        description="Render tricut scenes with tricut (exact reference) and Mitsuba 3 (volpath) and "
        "compare the mean radiance over translucent pixels and over the rest of the image."
    )
    p.add_argument("scenes", nargs="*", type=Path, help="tricut scene files (TOML)")
    p.add_argument("--eta", default=None, help="comma-separated eta values for every translucent material "
                   "(default: the scene's own)")
    p.add_argument("--spp", type=int, default=1024, help="Mitsuba samples per pixel in total [1024]")
    p.add_argument("--batches", type=int, default=8, help="independent Mitsuba renders the spp is split "
                   "into; their spread gives the standard error [8]")
    p.add_argument("--integrator", choices=["volpath", "volpathmis"], default="volpath",
                   help="Mitsuba's integrator: volpath (as exported) or volpathmis, whose spectral MIS "
                   "avoids the fireflies volpath makes in media whose sigma_t differs much between "
                   "channels [volpath]")
    p.add_argument("--width", type=int, help="image width (default: the scene's)")
    p.add_argument("--height", type=int, help="image height (default: the scene's)")
    p.add_argument("--tricut-spp", type=int, help="tricut's shading points per pixel (default: the scene's)")
    p.add_argument("--tricut-seeds", type=int, default=1, help="tricut renders with seeds 1..N; N > 1 "
                   "reports the spread of tricut's VPL/point sets as its standard error [1]")
    p.add_argument("--vpls", type=int, help="tricut --vpls")
    p.add_argument("--irradiance-points", type=int, help="tricut --irradiance-points")
    p.add_argument("--mask-spp", type=int, default=64, help="samples per pixel of the coverage mask [64]")
    p.add_argument("--black-twin", action="store_true", help="also render Mitsuba with the translucent "
                   "objects black and opaque, to compare the rest of the image without their light")
    p.add_argument("--tricut", default=None, help="the tricut binary (default: target/release/tricut, "
                   "else tricut on PATH)")
    p.add_argument("--out", type=Path, default=Path("mitsuba-check"), help="output directory [mitsuba-check]")
    p.add_argument("--self-test", action="store_true", help="test the parts that need no Mitsuba, and exit")
    a = p.parse_args(argv)
    if a.self_test:
        return a
    if not a.scenes:
        p.error("give at least one scene")
    for name in ("spp", "batches", "mask_spp", "tricut_seeds"):
        if getattr(a, name) < 1:
            p.error(f"--{name.replace('_', '-')}: must be >= 1")
    if a.spp < a.batches:
        p.error("--spp must be at least --batches")
    try:
        a.etas = [None] if a.eta is None else [float(x) for x in a.eta.split(",")]
    except ValueError:
        p.error(f"--eta: {a.eta!r} is not a comma-separated list of numbers")
    if a.tricut is None:
        local = Path(__file__).resolve().parent.parent / "target" / "release" / "tricut"
        a.tricut = str(local) if local.exists() else shutil.which("tricut")
        if a.tricut is None:
            p.error("no tricut binary: build it (cargo build --release) or pass --tricut")
    return a


def main(argv=None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        if args.self_test:
            self_test()
            return 0
        mi, np = import_mitsuba()
        args.out.mkdir(parents=True, exist_ok=True)
        rows = []
        for scene in args.scenes:
            for eta in args.etas:
                if eta is None:
                    etas = {m.get("eta") for m in load_toml(scene).get("materials", []) if m.get("type") == "translucent"}
                    if len(etas) != 1 or None in etas:
                        raise CheckError(f"{scene}: its translucent materials do not all set one eta; give --eta")
                    eta = etas.pop()
                rows.append(check_one(args, mi, np, scene, float(eta)))
                print(markdown_table(rows[-1:]), file=sys.stderr)
        meta = {
            "date_utc": time.strftime("%Y-%m-%d %H:%M", time.gmtime()),
            "mitsuba": mi.__version__,
            "variant": mi.variant(),
            "tricut": args.tricut,
        }
        tmp = args.out / ".results.json.tmp"
        tmp.write_text(json.dumps({"meta": meta, "rows": rows}, indent=2, allow_nan=False) + "\n")
        tmp.replace(args.out / "results.json")
        tmp = args.out / ".results.md.tmp"
        tmp.write_text(markdown_table(rows))
        tmp.replace(args.out / "results.md")
        print(markdown_table(rows))
        return 0
    except CheckError as e:
        print(f"mitsuba_check: error: {e}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
