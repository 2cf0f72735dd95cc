"""The long-lived Mitsuba 3 worker of ppm-drive's `--backend mitsuba`.

ppm-drive starts one worker per job slot and talks to it over a line-based
JSON protocol: one request per line on stdin, one reply per line on the
worker's original stdout (anything Mitsuba or a plugin prints goes to
stderr, which ppm-drive keeps in a log and quotes when something fails).
Python start-up, the scene load and Dr.Jit's kernel compilation are paid
once per worker, not once per iteration.

Requests and replies:

    {"cmd": "load", "scene": PATH, "defines": {NAME: VALUE}, "variant": V,
     "threads": N, "size": [W, H] | null, "plugin": PATH | null,
     "integrator": TYPE}
      -> {"ok": true, "variant": V, "mitsuba": VER, "drjit": VER,
          "width": W, "height": H, "spp": S, "max_depth": D, "rr_depth": R,
          "diffuse_area": A, "footprint": F, "bounding_radius": B,
          "warnings": [...]}
    {"cmd": "render", "iteration": I, "radius": R, "seed": S, "photons": M,
     "kernel": K, "output": PATH, "threads": N, "capacity": C, "spp": E}
      -> {"ok": true, "seconds": T, "width": W, "height": H, "stats": {...}}
         (PATH holds W*H*3 little-endian float32 RGB values, rows from the top)

"threads" (optional) sets Dr.Jit's thread count; "capacity" (optional) is
the photon-hit buffer to start with, which otherwise follows the last
iteration's count (the image does not depend on it: a full buffer is grown
and the photon pass redone); "spp" (optional, null or 0: the sensor's
sample count) is the eye samples per pixel of this iteration, which
ppm-drive's --photons auto chooses.
    {"cmd": "quit"}

Every failure is {"ok": false, "error": MESSAGE, "kind": KIND}, where KIND is
"scene" (the scene or a -D value is wrong: Mitsuba's own message), "variant"
(the variant cannot run here), "plugin" (the user's plugin cannot be used) or
"render" (this iteration failed).

The scene is loaded with mi.load_file(PATH, **defines) and rendered with the
worker's integrator (`ppm_direct`, or the user's TYPE from PLUGIN); of the
scene's own <integrator> only max_depth and rr_depth are used.
"""

import importlib.util
import json
import math
import os
import re
import sys
import time
import traceback
import xml.etree.ElementTree as ET

HERE = os.path.dirname(os.path.abspath(__file__))


def num(x):
    """A Python float from a scalar or a width-1 Dr.Jit value."""
    return float(x) if isinstance(x, (int, float)) else float(x[0])


def reply(out, **fields):
    out.write(json.dumps(fields) + "\n")
    out.flush()


class Failure(Exception):
    def __init__(self, kind, message):
        super().__init__(message)
        self.kind = kind


def declared_defaults(path):
    """The <default name=...> names of the scene file (not of its includes)."""
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError):
        return []
    return [d.get("name") for d in root.iter("default") if d.get("name")]


def scene_error(path, defines, err):
    """Mitsuba's message for a scene that does not load, with the names of
    -D values the scene does not declare spelled out."""
    msg = str(err).strip()
    unused = re.findall(r"-\s*\$(\w+)=", msg)
    if "unused parameters" in msg and unused:
        known = declared_defaults(path)
        names = ", ".join(f"-D {n}" for n in unused)
        decl = ", ".join(known) if known else "none"
        return (f"{names}: the scene declares no <default name=\"{unused[0]}\" .../> "
                f"(it declares: {decl})")
    return f"Mitsuba cannot load {path}: {msg}"


def has_media(scene):
    """Whether a shape bounds a medium or the sensor sits in one."""
    for shape in scene.shapes():
        if shape.interior_medium() is not None or shape.exterior_medium() is not None:
            return True
    return any(s.get_medium() is not None for s in scene.sensors())


def integrator_limits(scene):
    """max_depth and rr_depth of the scene's own integrator, if it says
    (Mitsuba's `direct` means paths of two segments: max_depth 2)."""
    text = str(scene.integrator()) if scene.integrator() is not None else ""
    if text.startswith("DirectIntegrator"):
        return 2, 5
    def number(name, default):
        m = re.search(name + r"\s*=\s*(-?\d+)", text)
        if not m:
            return default
        v = int(m.group(1))
        return -1 if v >= (1 << 31) else v
    return number("max_depth", -1), number("rr_depth", 5)


class Worker:
    def __init__(self):
        self.mi = None
        self.scene = None
        self.last_hits = 0

    def load(self, req):
        variant = req["variant"]
        import drjit as dr
        import mitsuba as mi
        if variant.startswith("llvm") and not dr.has_backend(dr.JitBackend.LLVM):
            where = os.environ.get("DRJIT_LIBLLVM_PATH", "(DRJIT_LIBLLVM_PATH unset)")
            raise Failure("variant", f"Dr.Jit found no usable LLVM library at {where}")
        if variant not in mi.variants():
            raise Failure("variant", f"variant {variant} is not in this Mitsuba build "
                          f"(it has: {', '.join(mi.variants())})")
        if not (variant.endswith("_rgb") or variant.endswith("_mono")):
            raise Failure("variant", f"variant {variant}: photons carry RGB (or mono) values; "
                          "use an *_rgb variant such as llvm_ad_rgb")
        mi.set_variant(variant)
        mi.set_log_level(mi.LogLevel.Warn)
        self.mi, self.dr = mi, dr
        threads = int(req.get("threads") or 0)
        if threads > 0 and not variant.startswith("scalar"):
            dr.set_thread_count(threads)
        sys.path.insert(0, HERE)
        import ppm_direct
        ppm_direct.register()
        self.integrator_type = req.get("integrator") or "ppm_direct"
        self.user_plugin = req.get("plugin")
        if self.user_plugin:
            self.load_plugin(self.user_plugin)
        path, defines = req["scene"], req.get("defines") or {}
        try:
            self.scene = mi.load_file(path, **defines)
        except Exception as e:  # Mitsuba raises RuntimeError for any scene problem
            raise Failure("scene", scene_error(path, defines, e)) from None
        if not self.scene.sensors():
            raise Failure("scene", f"{path} has no <sensor>")
        if self.integrator_type == "ppm_direct" and has_media(self.scene):
            raise Failure("scene", f"{path} has participating media (a shape's interior or exterior, or the "
                          "sensor's medium); the mitsuba backend's photon mapper (ppm_direct) stores no volume "
                          "photons and would render them as vacuum: render it with --backend builtin")
        self.sensor = self.scene.sensors()[0]
        film = self.sensor.film()
        crop = tuple(int(v) for v in film.crop_size())
        size = tuple(req["size"]) if req.get("size") else crop
        warnings = []
        if size != crop and abs(size[0] * crop[1] - size[1] * crop[0]) > max(size[0], crop[0]) * 1e-6 * max(size[1], crop[1]):
            raise Failure("scene", f"--size {size[0]}x{size[1]} has another aspect ratio than the scene's film "
                          f"({crop[0]}x{crop[1]}); the mitsuba backend keeps the scene's field of view, so give "
                          "a size with the same aspect ratio (or set the film's size with -D, if the scene declares it)")
        rfilter = film.rfilter().class_name() if hasattr(film.rfilter(), "class_name") else str(film.rfilter())
        if "Box" not in rfilter:
            warnings.append(f"the film's reconstruction filter is {rfilter}; the mitsuba backend averages "
                            "each pixel's samples with a box filter")
        self.size = size
        self.spp = self.sensor.sampler().sample_count()
        self.max_depth, self.rr_depth = integrator_limits(self.scene)
        # Smoke test of the variant: one tiny kernel (aborts here, not mid-run,
        # if the LLVM library is unusable).
        dr.eval(mi.Float(1.0) + dr.opaque(mi.Float, 1.0)) if not variant.startswith("scalar") else None
        info = self.radius_inputs()
        return dict(variant=variant, mitsuba=mi.__version__, drjit=dr.__version__,
                    width=size[0], height=size[1], spp=self.spp,
                    max_depth=self.max_depth, rr_depth=self.rr_depth,
                    warnings=warnings, **info)

    def load_plugin(self, path):
        spec = importlib.util.spec_from_file_location("ppm_user_plugin", path)
        if spec is None or spec.loader is None:
            raise Failure("plugin", f"cannot import {path} as a Python module")
        module = importlib.util.module_from_spec(spec)
        try:
            spec.loader.exec_module(module)
        except Exception as e:
            raise Failure("plugin", f"importing {path} failed: {type(e).__name__}: {e}") from None
        if hasattr(module, "register"):
            module.register()
        try:
            self.mi.load_dict({"type": self.integrator_type, "radius": 1.0, "seed": 0,
                               "photons": 1, "iteration": 1})
        except Exception as e:
            raise Failure("plugin", f"{path} does not provide a usable integrator "
                          f"'{self.integrator_type}' (it must call mi.register_integrator("
                          f"'{self.integrator_type}', ...) when imported, and accept the properties "
                          f"radius, seed, photons and iteration): {e}") from None

    def radius_inputs(self):
        """What ppm-drive's default-radius rule needs: the area of surfaces
        that always hold visible points (a BSDF with a diffuse lobe: Mitsuba's
        `Diffuse` flag, the built-in backend's rule in src/render/world.rs),
        the footprint of the centre pixel, and the scene's bounding radius."""
        mi, dr = self.mi, self.dr
        area = 0.0
        for shape in self.scene.shapes():
            bsdf = shape.bsdf()
            if bsdf is not None and mi.has_flag(bsdf.flags(), mi.BSDFFlags.Diffuse):
                area += num(shape.surface_area())
        film = self.sensor.film()
        full = mi.ScalarVector2f(film.size())
        off = mi.ScalarVector2f(film.crop_offset())
        crop = mi.ScalarVector2f(film.crop_size())
        step = crop[0] / self.size[0]
        centre = off + 0.5 * crop
        rays = []
        for dx in (0.0, step):
            pos = mi.Point2f((centre[0] + dx) / full[0], centre[1] / full[1])
            ray, _ = self.sensor.sample_ray(0.0, 0.5, pos, mi.Point2f(0.5, 0.5))
            rays.append(ray)
        d0, d1 = ([num(c) for c in r.d] for r in rays)
        angle = math.acos(max(-1.0, min(1.0, sum(a * b for a, b in zip(d0, d1)))))
        t = num(self.scene.ray_intersect(rays[0]).t)
        footprint = t * angle if math.isfinite(t) else 0.0
        radius = num(self.scene.bbox().bounding_sphere().radius)
        return dict(diffuse_area=area, footprint=footprint, bounding_radius=radius)

    def render(self, req):
        mi, dr = self.mi, self.dr
        threads = int(req.get("threads") or 0)
        if threads > 0 and not mi.variant().startswith("scalar") and threads != dr.thread_count():
            dr.set_thread_count(threads)
        props = {"type": self.integrator_type, "radius": float(req["radius"]),
                 "seed": int(req["seed"]), "photons": int(req["photons"]),
                 "iteration": int(req["iteration"])}
        if not self.user_plugin:
            capacity = req.get("capacity") or (int(self.last_hits * 1.25) + 1024 if self.last_hits else 0)
            props.update(kernel=req["kernel"], max_depth=self.max_depth, rr_depth=self.rr_depth,
                         capacity=int(capacity))
        t0 = time.perf_counter()
        integrator = mi.load_dict(props)
        if self.user_plugin:
            image = mi.render(self.scene, integrator=integrator, seed=int(req["seed"]) & 0xFFFFFFFF)
        else:
            image = integrator.render(self.scene, self.sensor, size=self.size,
                                      spp=int(req.get("spp") or 0))
        dr.eval(image)
        dr.sync_thread()
        seconds = time.perf_counter() - t0
        shape = tuple(image.shape)
        if len(shape) != 3 or shape[0] != self.size[1] or shape[1] != self.size[0] or shape[2] < 3:
            raise Failure("render", f"the integrator returned an image of shape {shape}, "
                          f"expected ({self.size[1]}, {self.size[0]}, 3)")
        if shape[2] > 3:
            image = image[:, :, :3]
        stats = dict(getattr(integrator, "stats", {}) or {})
        self.last_hits = int(stats.get("photon_hits", 0))
        # Raw little-endian float32 RGB, rows from the top (mi.Bitmap.write
        # deadlocks after dr.set_thread_count(1), and raw is all the driver needs).
        import numpy as np
        np.ascontiguousarray(np.asarray(image, dtype="<f4")).tofile(req["output"])
        return {"seconds": seconds, "width": self.size[0], "height": self.size[1], "stats": stats}


def main():
    # The protocol keeps the original stdout; everything else printed to
    # stdout (Mitsuba's log, a plugin's prints) goes to stderr.
    out = os.fdopen(os.dup(1), "w")
    os.dup2(2, 1)
    sys.stdout = sys.stderr
    worker = Worker()
    for line in sys.stdin:
        line = line.strip()
        if not line:
            continue
        try:
            req = json.loads(line)
            cmd = req.get("cmd")
            if cmd == "quit":
                break
            if cmd == "load":
                reply(out, ok=True, **worker.load(req))
            elif cmd == "render":
                if worker.scene is None:
                    raise Failure("render", "render before load")
                reply(out, ok=True, **worker.render(req))
            else:
                raise Failure("render", f"unknown command {cmd!r}")
        except Failure as f:
            reply(out, ok=False, kind=f.kind, error=str(f))
        except Exception as e:
            traceback.print_exc()
            reply(out, ok=False, kind="render", error=f"{type(e).__name__}: {e}")


if __name__ == "__main__":
    main()
