"""The Mitsuba 3 worker of `ppm-drive reference`: an independent reference
image from Mitsuba's own `path` integrator (`volpath` when the scene has
participating media), rendered in passes that ppm-drive averages, saves and
resumes.

It speaks the protocol of ppm_worker.py (whose helpers it imports from the
same directory): one JSON request per line on stdin, one reply per line on
the worker's original stdout; Mitsuba's own output goes to stderr, which
ppm-drive keeps in a log and quotes when something fails.

    {"cmd": "load", "scene": PATH, "defines": {NAME: VALUE}, "variant": V}
      -> {"ok": true, "variant": V, "mitsuba": VER, "drjit": VER,
          "width": W, "height": H, "integrator": "path" | "volpath",
          "max_depth": D, "rr_depth": R, "warnings": [...]}
    {"cmd": "render", "spp": N, "seed": S, "output": PATH}
      -> {"ok": true, "seconds": T, "width": W, "height": H}
         (PATH holds W*H*3 little-endian float32 RGB values, rows from the top)
    {"cmd": "quit"}

Every failure is {"ok": false, "error": MESSAGE, "kind": KIND}, KIND being
"scene" (Mitsuba cannot load the scene, or a -D value is wrong: Mitsuba's
own message), "variant" (the variant cannot run here) or "render".

The scene's own top-level <integrator> is replaced before Mitsuba loads it
(so a scene made for a photon-mapping integrator that Mitsuba does not know
still loads): by a `path` integrator that keeps its max_depth and rr_depth
properties, if it has them (a `direct` integrator becomes `path` with
max_depth 2, its meaning). The scene is then loaded with
mi.load_string(text, **defines), the scene's directory first on Mitsuba's
file resolver, which is what mi.load_file(PATH, **defines) does (so -D fills
the scene's <default> parameters exactly as `mitsuba -D` does). A scene with
a medium (a shape's interior or exterior, or the sensor's) is rendered with
`volpath` with the same max_depth and rr_depth.
"""

import json
import os
import sys
import time
import traceback
from xml.parsers import expat

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

from ppm_worker import Failure, has_media, integrator_limits, reply, scene_error  # noqa: E402

# The properties of the scene's integrator that the reference keeps.
KEPT = ("max_depth", "rr_depth")


def one_line(text):
    """Mitsuba's multi-line messages as one line."""
    return " ".join(part.strip() for part in str(text).splitlines() if part.strip())


def element_spans(data, wanted):
    """Byte spans (start, end) of the top-level elements of the XML `data`
    for which `wanted(depth, name, attrs)` holds (depth 1 is the root)."""
    spans, open_at, depth = [], {}, 0
    parser = expat.ParserCreate()

    def start(name, attrs):
        nonlocal depth
        depth += 1
        if wanted(depth, name, attrs):
            open_at[depth] = (parser.CurrentByteIndex, name, attrs)

    def end(name):
        nonlocal depth
        if depth in open_at:
            at, _, attrs = open_at.pop(depth)
            i, tag = parser.CurrentByteIndex, b"</" + name.encode()
            # At an end tag the index is its '<'; after an empty-element tag
            # it is just past its '/>'.
            closes = data.startswith(tag, i) and data[i + len(tag):i + len(tag) + 1] in (
                b">", b" ", b"\t", b"\r", b"\n")
            spans.append((depth, at, data.index(b">", i) + 1 if closes else i, name, attrs))
        depth -= 1

    parser.StartElementHandler, parser.EndElementHandler = start, end
    parser.Parse(data, True)
    return spans


def with_path_integrator(path):
    """The scene file's text with its top-level <integrator> replaced by a
    `path` one that keeps its max_depth and rr_depth properties, every other
    line where it was (so that Mitsuba's messages point at the right line);
    None if the file cannot be read this way (Mitsuba then loads it itself,
    and says what is wrong)."""
    try:
        with open(path, "rb") as f:
            data = f.read()
        spans = element_spans(data, lambda d, n, a: (d >= 2 and n == "integrator")
                              or (d >= 3 and a.get("name") in KEPT))
        data.decode("utf-8")
    except (OSError, expat.ExpatError, UnicodeDecodeError):
        return None
    top = [s for s in spans if s[0] == 2 and s[3] == "integrator"]
    if not top:
        # No integrator here (or one in an included file, which Mitsuba
        # would then see twice): Mitsuba loads the file as it is.
        return None
    # A wrapping integrator (aov, moment, ...) takes the settings of the
    # innermost one, as the built-in loader does
    # (src/scene/mitsuba/integrator.rs).
    inner = max((s for s in spans if s[3] == "integrator" and top[0][1] <= s[1] < top[0][2]),
                key=lambda s: s[0])
    depth, begin, end = inner[0], inner[1], inner[2]
    kept, names = [], set()
    for d, a, b, n, attrs in spans:
        if n != "integrator" and d == depth + 1 and begin < a < end \
                and attrs.get("name") not in names:
            names.add(attrs.get("name"))
            kept.append(data[a:b])
    if inner[4].get("type") == "direct" and "max_depth" not in names:
        # Mitsuba's `direct` is emitters seen directly plus one bounce to a
        # light: a path of at most two segments, as the built-in loader
        # reads it (src/scene/mitsuba/integrator.rs).
        kept.append(b'<integer name="max_depth" value="2"/>')
    first = b'<integrator type="path">' + b"".join(kept) + b"</integrator>"
    # A second top-level <integrator> (Mitsuba would refuse it) goes too.
    for k, (_, a, b, _, _) in reversed(list(enumerate(top))):
        new = first if k == 0 else b""
        new += b"\n" * (data[a:b].count(b"\n") - new.count(b"\n"))
        data = data[:a] + new + data[b:]
    return data.decode()


class Reference:
    def __init__(self):
        self.scene = None

    def load(self, req):
        import drjit as dr
        import mitsuba as mi
        variant = req["variant"]
        if variant.startswith("llvm") and not dr.has_backend(dr.JitBackend.LLVM):
            where = os.environ.get("DRJIT_LIBLLVM_PATH", "(DRJIT_LIBLLVM_PATH unset)")
            raise Failure("variant", f"Dr.Jit found no usable LLVM library at {where}")
        if variant not in mi.variants():
            raise Failure("variant", f"variant {variant} is not in this Mitsuba build "
                          f"(it has: {', '.join(mi.variants())})")
        mi.set_variant(variant)
        mi.set_log_level(mi.LogLevel.Warn)
        if not variant.startswith("scalar"):
            # Smoke test: an unusable LLVM library aborts here, not mid-render.
            dr.eval(mi.Float(1.0) + dr.opaque(mi.Float, 1.0))
        self.mi, self.dr = mi, dr
        path, defines = req["scene"], req.get("defines") or {}
        text = with_path_integrator(path)
        try:
            if text is None:
                self.scene = mi.load_file(path, **defines)
            else:
                mi.file_resolver().prepend(os.path.dirname(os.path.abspath(path)))
                self.scene = mi.load_string(text, **defines)
        except Exception as e:  # Mitsuba raises RuntimeError for any scene problem
            # The lines are the file's own (with_path_integrator keeps them).
            e = RuntimeError(str(e).replace("At string (", f"At {path} ("))
            raise Failure("scene", one_line(scene_error(path, defines, e))) from None
        if not self.scene.sensors():
            raise Failure("scene", f"{path} has no <sensor>")
        film = self.scene.sensors()[0].film()
        self.size = tuple(int(v) for v in film.crop_size())
        warnings = []
        rf = film.rfilter()
        rfilter = rf.class_name() if hasattr(rf, "class_name") else str(rf)
        if "Box" not in rfilter:
            warnings.append(f"the film's reconstruction filter is {rfilter}, not box: the average "
                            "of the passes is close to, but not exactly, one render of all the samples")
        max_depth, rr_depth = integrator_limits(self.scene)
        kind = "volpath" if has_media(self.scene) else "path"
        self.integrator = mi.load_dict({"type": kind, "max_depth": max_depth, "rr_depth": rr_depth})
        return dict(variant=variant, mitsuba=mi.__version__, drjit=dr.__version__,
                    width=self.size[0], height=self.size[1], integrator=kind,
                    max_depth=max_depth, rr_depth=rr_depth, warnings=warnings)

    def render(self, req):
        import numpy as np
        mi, dr = self.mi, self.dr
        t0 = time.perf_counter()
        image = mi.render(self.scene, integrator=self.integrator, spp=int(req["spp"]),
                          seed=int(req["seed"]))
        dr.eval(image)
        dr.sync_thread()
        seconds = time.perf_counter() - t0
        a = np.asarray(image, dtype="<f4")
        if a.ndim != 3 or a.shape[:2] != (self.size[1], self.size[0]):
            raise Failure("render", f"Mitsuba returned an image of shape {a.shape}, "
                          f"expected ({self.size[1]}, {self.size[0]}, 3)")
        a = np.repeat(a, 3, axis=2) if a.shape[2] == 1 else a[:, :, :3]
        # Raw, as ppm_worker.py writes it (mi.Bitmap.write can deadlock).
        np.ascontiguousarray(a).tofile(req["output"])
        return {"seconds": seconds, "width": self.size[0], "height": self.size[1]}


def main():
    # The protocol keeps the original stdout; everything else goes to stderr.
    out = os.fdopen(os.dup(1), "w")
    os.dup2(2, 1)
    sys.stdout = sys.stderr
    worker = Reference()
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
            elif cmd == "render" and worker.scene is not None:
                reply(out, ok=True, **worker.render(req))
            else:
                raise Failure("render", f"unexpected command {cmd!r}")
        except Failure as f:
            reply(out, ok=False, kind=f.kind, error=str(f))
        except Exception as e:
            traceback.print_exc()
            reply(out, ok=False, kind="render", error=one_line(f"{type(e).__name__}: {e}"))


if __name__ == "__main__":
    main()
