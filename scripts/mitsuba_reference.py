#!/usr/bin/env python3
"""Render a Mitsuba 3 scene with Mitsuba's own `path` integrator: the ground
truth that ppm-drive's built-in photon mapper is compared against.

Usage (normally through scripts/mitsuba-reference.sh, which picks the Mitsuba
environment made by `ppm-drive setup mitsuba` and sets DRJIT_LIBLLVM_PATH):

    mitsuba-reference.sh render SCENE.xml -o OUT.exr [--spp N] [--pass-spp P]
                         [--seed S] [--variant V] [-D name=value ...]
                         [--png PREVIEW.png]
    mitsuba-reference.sh compare A.exr B.exr [--threshold T]

render
    Loads SCENE.xml with mi.load_file(SCENE, **params), where params are the
    -D name=value pairs (they fill the scene's <default name=...> parameters,
    exactly like `mitsuba -D name=value`; Mitsuba rejects names the scene
    does not declare). The scene's own <integrator> is used, so the scene
    must declare `<integrator type="path">` (checked). --spp overrides the
    sampler's sample_count; the samples are split into passes of --pass-spp
    samples (default 1024), each rendered with seed S * 65536 + pass and
    averaged in float64. With the box reconstruction filter that the
    ppm-drive scenes use, this average equals one render with N samples per
    pixel. The result is written as an RGB float32 OpenEXR, with the
    settings (command, variant, versions, spp, seconds) stored as EXR
    header attributes. --png writes an sRGB 8-bit preview as well.
    The variant defaults to llvm_ad_rgb and falls back to scalar_rgb when
    the LLVM back end cannot be initialised.

compare
    Prints, for two renders of the same scene with different seeds:
      mean_ratio    mean(A) / mean(B) over all pixels and channels
      rel_rmse      RMS(A - B) / mean((A + B) / 2)
      ref_noise     rel_rmse / sqrt(2): the relative RMS noise of ONE render
      pixel_noise   RMS over "lit" pixels of the per-pixel relative noise of one
                    render, |A - B| / (sqrt(2) * (A + B) / 2) on the luminance;
                    lit = luminance >= threshold * mean luminance (default 0.25)
      p90_pixel     90th percentile of the same per-pixel relative noise

Commands used for the stored references (tests/data/references/README.md
has the timings and measured noise):

    scripts/mitsuba-reference.sh render examples/cornell-caustic/scene.xml \
        -o tests/data/references/cornell-caustic.exr -D res=128 --spp 65536 --seed 1
    scripts/mitsuba-reference.sh render examples/light-fixture/scene.xml \
        -o tests/data/references/light-fixture.exr -D res=128 --spp 65536 --seed 1
    scripts/mitsuba-reference.sh render examples/mitsuba-materials/scene.xml \
        -o tests/data/references/mitsuba-materials.exr --spp 65536 --seed 1

and the second-seed renders for the noise estimate (kept out of the repo):

    scripts/mitsuba-reference.sh render examples/cornell-caustic/scene.xml \
        -o /tmp/cornell-caustic-seed2.exr -D res=128 --spp 65536 --seed 2
    scripts/mitsuba-reference.sh compare tests/data/references/cornell-caustic.exr \
        /tmp/cornell-caustic-seed2.exr
    (same for light-fixture)
"""

import argparse
import math
import os
import shlex
import sys
import time


def _import_mitsuba():
    try:
        import drjit as dr  # noqa: F401
        import mitsuba as mi
    except ImportError as e:
        sys.exit(f"mitsuba_reference: cannot import mitsuba ({e}); "
                 "run scripts/install-deps.sh and use scripts/mitsuba-reference.sh")
    return mi


def _set_variant(mi, wanted):
    candidates = [wanted] if wanted != "auto" else ["llvm_ad_rgb", "scalar_rgb"]
    last = None
    for v in candidates:
        try:
            mi.set_variant(v)
            if v.startswith("llvm"):
                # Force the JIT back end to initialise now, so that a missing
                # or too old libLLVM is detected here and not mid-render
                # (LLVM 14/15 abort with "Cannot select ... fminimum").
                import drjit as dr
                x = dr.llvm.Float([1.0, 2.0])
                dr.eval(x + 1.0)
                ver = dr.detail.llvm_version()
                if ver[0] < 16:
                    raise RuntimeError(f"libLLVM {ver[0]}.{ver[1]} is too old; install "
                                       "libllvm19 and set DRJIT_LIBLLVM_PATH")
            return v
        except Exception as e:  # noqa: BLE001 - any failure means "try the next"
            last = e
            print(f"mitsuba_reference: variant {v} unavailable: {e}", file=sys.stderr)
    sys.exit(f"mitsuba_reference: no usable variant ({last})")


def _parse_defines(pairs):
    params = {}
    for p in pairs:
        if "=" not in p:
            sys.exit(f"mitsuba_reference: -D expects name=value, got {p!r}")
        k, v = p.split("=", 1)
        params[k.strip()] = v.strip()
    return params


def _read_exr(mi, path):
    import numpy as np
    bmp = mi.Bitmap(path)
    if bmp.channel_count() >= 3:
        bmp = bmp.convert(mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.Float32, False)
    return np.array(bmp, dtype=np.float64)


def cmd_render(args):
    import numpy as np
    mi = _import_mitsuba()
    import drjit as dr

    variant = _set_variant(mi, args.variant)
    params = _parse_defines(args.define)

    t0 = time.time()
    try:
        scene = mi.load_file(args.scene, **params)
    except Exception as e:  # noqa: BLE001 - report Mitsuba's parser message plainly
        sys.exit(f"mitsuba_reference: cannot load {args.scene}: {e}")
    integrator = scene.integrator()
    iname = str(integrator).split("[")[0].strip()
    if iname != "PathIntegrator":
        sys.exit(f"mitsuba_reference: the scene's integrator is {iname}, expected `path`")
    sensor = scene.sensors()[0]
    film = sensor.film()
    if "BoxFilter" not in str(film.rfilter()):
        print("mitsuba_reference: warning: the film's rfilter is not `box`; "
              "pass-averaging is still correct but pixels are blurred "
              f"({film.rfilter()})", file=sys.stderr)
    spp = args.spp if args.spp else sensor.sampler().sample_count()
    pass_spp = max(1, min(args.pass_spp, spp))
    n_passes = (spp + pass_spp - 1) // pass_spp
    if args.seed < 0 or args.seed >= 65536:
        sys.exit("mitsuba_reference: --seed must be in [0, 65535]")

    size = film.crop_size()
    acc = None
    done = 0
    for k in range(n_passes):
        n = min(pass_spp, spp - done)
        img = mi.render(scene, spp=n, seed=args.seed * 65536 + k)
        dr.sync_thread()
        a = np.array(img, dtype=np.float64)[..., :3] * n
        acc = a if acc is None else acc + a
        done += n
        if not args.quiet:
            el = time.time() - t0
            print(f"\rmitsuba_reference: {done}/{spp} spp, {el:.0f} s, "
                  f"eta {el / done * (spp - done):.0f} s   ", end="", file=sys.stderr)
    if not args.quiet:
        print(file=sys.stderr)
    seconds = time.time() - t0
    out = (acc / done).astype(np.float32)
    if not np.all(np.isfinite(out)):
        sys.exit("mitsuba_reference: the render contains NaN/Inf")

    bmp = mi.Bitmap(out, mi.Bitmap.PixelFormat.RGB)
    md = bmp.metadata()
    argv = " ".join(shlex.quote(a) for a in sys.argv)
    md["ppm_drive.command"] = argv
    md["ppm_drive.variant"] = variant
    md["ppm_drive.mitsuba_version"] = mi.__version__
    md["ppm_drive.spp"] = str(done)
    md["ppm_drive.seed"] = str(args.seed)
    md["ppm_drive.seconds"] = f"{seconds:.1f}"
    md["ppm_drive.params"] = " ".join(f"{k}={v}" for k, v in sorted(params.items()))
    os.makedirs(os.path.dirname(os.path.abspath(args.output)), exist_ok=True)
    bmp.write(args.output)
    if args.png:
        bmp.convert(mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.UInt8, True).write(args.png)
    mean = out.reshape(-1, 3).mean(axis=0)
    print(f"mitsuba_reference: wrote {args.output} ({size[0]}x{size[1]}, {done} spp, "
          f"variant {variant}, mitsuba {mi.__version__}, {seconds:.1f} s wall, "
          f"mean RGB {mean[0]:.5f} {mean[1]:.5f} {mean[2]:.5f})")


def cmd_compare(args):
    import numpy as np
    mi = _import_mitsuba()
    mi.set_variant("scalar_rgb")
    a = _read_exr(mi, args.a)[..., :3]
    b = _read_exr(mi, args.b)[..., :3]
    if a.shape != b.shape:
        sys.exit(f"mitsuba_reference: shapes differ: {a.shape} vs {b.shape}")
    m = 0.5 * (a + b)
    rel_rmse = math.sqrt(float(np.mean((a - b) ** 2))) / float(np.mean(m))
    w = np.array([0.2126, 0.7152, 0.0722])
    la, lb = a @ w, b @ w
    lm = 0.5 * (la + lb)
    lit = lm >= args.threshold * lm.mean()
    rel = np.abs(la - lb)[lit] / (math.sqrt(2.0) * lm[lit])
    print(f"mean_ratio  {a.mean() / b.mean():.5f}")
    print(f"rel_rmse    {rel_rmse:.5f}")
    print(f"ref_noise   {rel_rmse / math.sqrt(2.0):.5f}")
    print(f"pixel_noise {math.sqrt(float(np.mean(rel ** 2))):.5f}  "
          f"(lit pixels: {int(lit.sum())} of {lit.size})")
    print(f"p90_pixel   {float(np.percentile(rel, 90)):.5f}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("render", help="render SCENE with Mitsuba's path integrator")
    r.add_argument("scene")
    r.add_argument("-o", "--output", required=True, help="output .exr")
    r.add_argument("-D", dest="define", action="append", default=[],
                   metavar="NAME=VALUE", help="scene parameter (<default name=...>)")
    r.add_argument("--spp", type=int, default=0,
                   help="samples per pixel (default: the scene's sample_count)")
    r.add_argument("--pass-spp", type=int, default=1024,
                   help="samples per pixel per render pass (default 1024)")
    r.add_argument("--seed", type=int, default=1, help="seed in [0, 65535] (default 1)")
    r.add_argument("--variant", default="auto",
                   help="Mitsuba variant (default: llvm_ad_rgb, else scalar_rgb)")
    r.add_argument("--png", help="also write an sRGB preview PNG")
    r.add_argument("-q", "--quiet", action="store_true")
    c = sub.add_parser("compare", help="noise statistics of two renders")
    c.add_argument("a")
    c.add_argument("b")
    c.add_argument("--threshold", type=float, default=0.25,
                   help="lit pixel: luminance >= threshold * mean (default 0.25)")
    args = ap.parse_args()
    if args.cmd == "render":
        cmd_render(args)
    else:
        cmd_compare(args)


if __name__ == "__main__":
    main()
