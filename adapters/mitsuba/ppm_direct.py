"""ppm_direct: one iteration of memoryless progressive photon mapping inside
Mitsuba 3 (Knaus & Zwicker 2011, Fig. 3, lines 4-13), as an integrator.

Mitsuba 3 has no photon mapper. This module registers one, of type
``ppm_direct``, with ``mi.register_integrator``. One ``mi.render`` call is one
direct-visualization photon-mapping render at a fixed global radius: the
driver (ppm-drive) shrinks the radius between iterations (Eq. 15/16) and
averages the images; this file knows nothing of the schedule.

Properties (all passed by the driver for each iteration):

    radius     float   global gather radius r_i, world units (required)
    seed       int     the iteration's seed (non-negative, below 2^63)
    iteration  int     the iteration's index (only reported)
    photons    int     photon paths emitted in this iteration (M)
    kernel     string  box | gaussian | epanechnikov | biweight (unit integral,
                       the same kernels as ppm-drive's built-in backend)
    max_depth  int     longest path in segments, Mitsuba `path` meaning (-1: none)
    rr_depth   int     path depth at which Russian roulette starts
    capacity   int     photon-hit buffer size to start with (grown as needed)

One iteration:

1. Photons. M paths leave the emitters, each chosen in proportion to its
   power (estimated once per iteration from a fixed set of its own rays,
   ``Emitter.sample_ray``), are
   traced with BSDF sampling in importance mode and Russian roulette, and
   leave a hit (position, incident direction, geometric normal, flux Phi/M,
   path index, depth) at every surface whose BSDF has a smooth (non-delta)
   lobe. Hits go into a preallocated buffer through ``dr.scatter_inc``; if the
   buffer overflows, it is grown to fit and the pass is redone with the same
   random numbers, so no photon is ever dropped.
2. Grid. Hits are hashed into cells of one kernel support. They are put into
   cell order with a stable ``dr.argsort`` on (cell, path, depth): the slots
   that ``scatter_inc`` hands out depend on thread timing, the sort key does
   not, so the image depends only on the seed. Cell counts come from an
   integer ``scatter_reduce`` and their starts from ``dr.prefix_sum``.
3. Eye paths. Each pixel gets ``sample_count`` jittered samples. A sample
   adds the emission it sees, gathers at every surface with a smooth lobe,
   and continues through the delta (and null) lobes only, so a plastic-like
   BSDF is split exactly into its smooth part (gathered) and its delta part
   (followed). The gather is Eq. 1: L = sum_j k_r(x_j - x) f(wi_j, wo) Phi_j,
   with f from ``BSDF.eval`` (divided by its cosine), over the hits within
   the kernel support that lie on the same side of a surface of nearly the
   same orientation (normals within cos 0.8) and near the tangent plane of
   the hit (0.6 supports), as in the built-in backend.

Glossy surfaces are estimated where the eye path first meets them: the
BSDF is evaluated against each photon's direction, so a very glossy surface
converges slowly (the variance grows with the BSDF's peak, paper Eq. 3 and
Fig. 9) and, at a fixed radius, is blurred over the gather disc.

The same code runs in the vectorised variants (``llvm_ad_rgb``,
``cuda_ad_rgb``: one wavefront of all photons, then of all eye samples) and
in ``scalar_rgb`` (the same per-lane functions, called once per photon and per
eye sample, with lists for the buffers). Each lane's random numbers come from
a PCG32 stream chosen by (iteration seed, stream, lane), so both give the same
random decisions.
"""

import math

import drjit as dr
import mitsuba as mi

KERNELS = ("box", "gaussian", "epanechnikov", "biweight")
GAUSSIAN_TRUNCATION = 3.0
# A hit counts only if the normals agree this well and the eye point lies
# within this fraction of the support from the hit's tangent plane (the
# built-in backend's NORMAL_AGREEMENT and PLANE_TOLERANCE).
NORMAL_AGREEMENT = 0.8
PLANE_TOLERANCE = 0.6
# Path depths are kept in 8 bits of the sort key.
MAX_BOUNCES = 255
# Random streams (the driver's (master seed, iteration, stream) rule).
STREAM_EYE = 1
STREAM_PHOTON = 2
STREAM_POWER = 3
# Rays per emitter for its power estimate.
EMITTER_SAMPLES = 1 << 12
MASK64 = (1 << 64) - 1


def splitmix64(x):
    x = (x + 0x9E3779B97F4A7C15) & MASK64
    x = ((x ^ (x >> 30)) * 0xBF58476D1CE4E5B9) & MASK64
    x = ((x ^ (x >> 27)) * 0x94D049BB133111EB) & MASK64
    return x ^ (x >> 31)


def stream_state(seed, stream):
    """The PCG32 initial state of a stream: a function of (seed, stream)."""
    return splitmix64(splitmix64(seed) ^ stream)


def kernel_weight(kernel, d2, r):
    """k_r at squared distance d2 (zero outside the support), normalised to
    unit integral over the plane; the same four kernels as ppm-drive's
    src/kernel.rs."""
    inv_area = 1.0 / (math.pi * r * r)
    u2 = d2 * (1.0 / (r * r))
    if kernel == "box":
        return dr.select(u2 < 1.0, inv_area, 0.0)
    if kernel == "epanechnikov":
        return dr.select(u2 < 1.0, 2.0 * inv_area * (1.0 - u2), 0.0)
    if kernel == "biweight":
        return dr.select(u2 < 1.0, 3.0 * inv_area * (1.0 - u2) * (1.0 - u2), 0.0)
    t2 = GAUSSIAN_TRUNCATION * GAUSSIAN_TRUNCATION
    norm = 0.5 * inv_area / (1.0 - math.exp(-0.5 * t2))
    return dr.select(u2 < t2, norm * dr.exp(-0.5 * u2), 0.0)


def kernel_support(kernel):
    return GAUSSIAN_TRUNCATION if kernel == "gaussian" else 1.0


class BufferFull(Exception):
    """The photon-hit buffer overflowed; carries the count needed."""

    def __init__(self, needed):
        super().__init__(needed)
        self.needed = needed


# A photon hit is one 64-byte record of four Vector4f, so that the reorder
# into cell order and the gather read one cache line per hit:
#   (px, py, pz, depth), (wx, wy, wz, 0), (nx, ny, nz, 0), (Phi_r, Phi_g, Phi_b, 0)
# with w the direction towards where the photon came from and n the
# geometric normal on that side. Path index and depth are also kept apart as
# integers, for the sort key.
RECORD = 4


def hit_record(p, depth, w, n, phi):
    return [mi.Vector4f(p.x, p.y, p.z, mi.Float(depth)), mi.Vector4f(w.x, w.y, w.z, 0),
            mi.Vector4f(n.x, n.y, n.z, 0), mi.Vector4f(phi.x, phi.y, phi.z, 0)]


class JitOps:
    """Buffer operations of the vectorised variants (Dr.Jit arrays)."""

    scalar = False

    def lanes(self, n):
        return dr.arange(mi.UInt32, n)

    def rng(self, state, lane):
        r = mi.PCG32(size=dr.width(lane))
        r.seed(dr.opaque(mi.UInt64, state), mi.UInt64(lane))
        return r

    def new_store(self, capacity):
        return JitStore(capacity)

    def gather(self, kind, buf, index, active):
        return dr.gather(kind, buf, index, active)

    def record(self, buf, index, active):
        """The four Vector4f of hit `index` (one cache line)."""
        return [dr.gather(mi.Vector4f, buf, index * RECORD + k, active) for k in range(RECORD)]

    def const(self, kind, value):
        """A per-iteration constant as an opaque variable, so that a new
        radius or seed does not make Dr.Jit compile the kernels again."""
        return dr.opaque(kind, value)

    def emission(self, scene, si, active):
        return si.emitter(scene, active).eval(si, active)

    def run(self, fn, n):
        """Runs the per-lane function on all n lanes at once."""
        return fn(self.lanes(n))


class JitStore:
    def __init__(self, capacity):
        self.capacity = capacity
        self.counter = dr.zeros(mi.UInt32, 1)
        self.buf = dr.zeros(mi.Float, capacity * RECORD * 4)
        self.path = dr.zeros(mi.UInt32, capacity)
        self.depth = dr.zeros(mi.UInt32, capacity)

    def put(self, active, record, path, depth):
        slot = dr.scatter_inc(self.counter, mi.UInt32(0), active)
        ok = active & (slot < dr.opaque(mi.UInt32, self.capacity))
        for k, v in enumerate(record):
            dr.scatter(self.buf, v, slot * RECORD + k, ok)
        dr.scatter(self.path, path, slot, ok)
        dr.scatter(self.depth, depth, slot, ok)

    def finish(self):
        dr.eval(self.counter, self.buf, self.path, self.depth)
        n = int(self.counter[0])
        if n > self.capacity:
            raise BufferFull(n)
        return n


class ScalarOps:
    """The same operations for ``scalar_rgb``: one lane at a time."""

    scalar = True

    def rng(self, state, lane):
        r = mi.PCG32()
        r.seed(state, lane)
        return r

    def new_store(self, capacity):
        return ScalarStore()

    def gather(self, kind, buf, index, active):
        return kind(buf[index]) if active else kind(0)

    def record(self, buf, index, active):
        return buf[index] if active else [mi.Vector4f(0)] * RECORD

    def const(self, kind, value):
        return kind(value)

    def emission(self, scene, si, active):
        emitter = si.emitter(scene, active) if active else None
        return emitter.eval(si, active) if emitter is not None else mi.Color3f(0)

    def run(self, fn, n):
        return [fn(lane) for lane in range(n)]


class ScalarStore:
    def __init__(self):
        self.buf, self.path, self.depth = [], [], []

    def put(self, active, record, path, depth):
        if active:
            self.buf.append(record)
            self.path.append(int(path))
            self.depth.append(int(depth))

    def finish(self):
        return len(self.buf)


def lnot(mask):
    """Logical not of a mask, for JIT masks and Python bools alike."""
    return dr.select(mask, mi.Bool(False), mi.Bool(True))


def russian_roulette(rng, throughput, start, roulette):
    """Russian roulette where `roulette` holds: the path survives with
    probability min(max(throughput) / start, 0.95) and is reweighted by its
    inverse. Returns the throughput and whether the path goes on. Draws one
    random number whether or not the lane plays."""
    q = dr.minimum(dr.max(throughput) / start, 0.95)
    survive = rng.next_float32() < q
    throughput = dr.select(roulette, throughput / dr.maximum(q, 1e-12), throughput)
    return throughput, lnot(roulette) | survive


def oriented(n, w):
    """The normal n flipped to the side of direction w."""
    return dr.select(dr.dot(n, w) >= 0, n, -n)


def cell_of(p, origin, inv_cell):
    return mi.Vector3i(dr.floor((p - origin) * inv_cell))


def cell_hash(c, mask):
    x = mi.UInt32(c.x) * 73856093
    y = mi.UInt32(c.y) * 19349663
    z = mi.UInt32(c.z) * 83492791
    return (x ^ y ^ z) & mask


class PPMDirect(mi.SamplingIntegrator):
    def __init__(self, props):
        super().__init__(props)
        if not props.has_property("radius"):
            raise ValueError("ppm_direct: the 'radius' property is required")
        self.radius = float(props["radius"])
        self.seed = int(props.get("seed", 0))
        self.iteration = int(props.get("iteration", 0))
        self.photons = int(props.get("photons", 100000))
        self.kernel = str(props.get("kernel", "box"))
        max_depth = int(props.get("max_depth", -1))
        self.max_depth = (1 << 32) - 1 if max_depth < 0 else max_depth
        self.rr_depth = int(props.get("rr_depth", 5))
        self.capacity = int(props.get("capacity", 0)) or 3 * self.photons
        if not (self.radius > 0 and math.isfinite(self.radius)):
            raise ValueError(f"ppm_direct: radius must be positive and finite (got {self.radius})")
        if self.kernel not in KERNELS:
            raise ValueError(f"ppm_direct: unknown kernel '{self.kernel}' (known: {', '.join(KERNELS)})")
        if not 0 < self.photons < (1 << 32):
            raise ValueError(f"ppm_direct: photons must be between 1 and 2^32-1 (got {self.photons})")
        if not 0 <= self.seed < (1 << 63):
            raise ValueError("ppm_direct: seed must be in [0, 2^63)")
        self.ops = ScalarOps() if mi.variant().startswith("scalar") else JitOps()
        # What the last render did, for the worker's report.
        self.stats = {}

    # ---- 1. photons ---------------------------------------------------------
    def emitter_powers(self, scene):
        """Each emitter's power (mean RGB flux), from EMITTER_SAMPLES rays of
        its own with fixed random numbers: the same for every iteration, so
        it only shapes the variance, never the mean."""
        ops, powers = self.ops, []
        for k, emitter in enumerate(scene.emitters()):
            if ops.scalar:
                total = 0.0
                for lane in range(EMITTER_SAMPLES):
                    rng = ops.rng(stream_state(k, STREAM_POWER), lane)
                    u = [rng.next_float32() for _ in range(5)]
                    _, w = emitter.sample_ray(0.0, u[0], mi.Point2f(u[1], u[2]), mi.Point2f(u[3], u[4]))
                    total += sum(w) / 3.0
                powers.append(total / EMITTER_SAMPLES)
            else:
                rng = ops.rng(stream_state(k, STREAM_POWER), dr.arange(mi.UInt32, EMITTER_SAMPLES))
                u = [rng.next_float32() for _ in range(5)]
                _, w = emitter.sample_ray(0.0, u[0], mi.Point2f(u[1], u[2]), mi.Point2f(u[3], u[4]))
                powers.append(float(dr.mean(w.x + w.y + w.z)[0]) / 3.0)
        return powers

    def trace_photons(self, scene, store):
        ops, m = self.ops, self.photons
        state = stream_state(self.seed, STREAM_PHOTON)
        ctx = mi.BSDFContext(mi.TransportMode.Importance)
        max_depth = min(self.max_depth, MAX_BOUNCES)
        inv_m = ops.const(mi.Float, 1.0 / m)
        powers = self.emitter_powers(scene)
        if not powers or not sum(p for p in powers if math.isfinite(p)) > 0:
            return store.finish()
        powers = [p if math.isfinite(p) and p > 0 else 0.0 for p in powers]
        if ops.scalar:
            pick = mi.DiscreteDistribution(powers)
            emitters = scene.emitters()
        else:
            pick = mi.DiscreteDistribution(mi.Float(powers))
            emitters = scene.emitters_dr()

        def lane_fn(lane):
            rng = ops.rng(state, lane)
            index, _, pmf = pick.sample_reuse_pmf(rng.next_float32())
            emitter = emitters[index] if ops.scalar else dr.gather(mi.EmitterPtr, emitters, index)
            u = rng.next_float32()
            s2 = mi.Point2f(rng.next_float32(), rng.next_float32())
            s3 = mi.Point2f(rng.next_float32(), rng.next_float32())
            ray, weight = emitter.sample_ray(0.0, u, s2, s3, True)
            phi = mi.Color3f(weight) * (inv_m / pmf)
            phi_max0 = dr.max(phi)
            active = mi.Bool(phi_max0 > 0)

            def body(ray, phi, depth, active, rng):
                si = scene.ray_intersect(ray, active)
                active &= si.is_valid()
                depth = depth + 1
                if ops.scalar and not active:
                    return ray, phi, depth, False, rng
                bsdf = si.bsdf(ray)
                flags = bsdf.flags()
                wi = -ray.d
                n = oriented(si.n, wi)
                store.put(active & mi.has_flag(flags, mi.BSDFFlags.Smooth) & (depth < max_depth),
                          hit_record(si.p, depth, wi, n, phi), mi.UInt32(lane), depth)
                s1 = rng.next_float32()
                s2 = mi.Point2f(rng.next_float32(), rng.next_float32())
                bs, bw = bsdf.sample(ctx, si, s1, s2, active)
                phi, survive = russian_roulette(rng, phi * bw, phi_max0, active & (depth >= self.rr_depth))
                active &= survive & (depth + 1 < max_depth) & (dr.max(phi) > 0)
                ray = si.spawn_ray(si.to_world(bs.wo))
                return ray, phi, depth, active, rng

            dr.while_loop(
                (ray, phi, mi.UInt32(0), active, rng),
                lambda ray, phi, depth, active, rng: active,
                body,
                label="ppm_photons",
            )

        ops.run(lane_fn, m)
        return store.finish()

    def photon_pass(self, scene):
        """Traces the photons, growing the buffer until every hit fits."""
        grown = 0
        while True:
            store = self.ops.new_store(self.capacity)
            try:
                n = self.trace_photons(scene, store)
                return store, n, grown
            except BufferFull as full:
                limit = (1 << 31) - 1
                if full.needed > limit:
                    raise RuntimeError(
                        f"{full.needed} photon hits do not fit a buffer of at most {limit}; "
                        "use fewer --photons per iteration") from None
                del store
                self.capacity = min(limit, int(full.needed * 1.25) + 1024)
                grown += 1

    # ---- 2. grid --------------------------------------------------------------
    def build_grid(self, scene, store, n):
        ops = self.ops
        support = kernel_support(self.kernel) * self.radius
        bbox = scene.bbox()
        lo, hi = mi.ScalarPoint3f(bbox.min), mi.ScalarPoint3f(bbox.max)
        if max(hi[k] - lo[k] for k in range(3)) / support > (1 << 30):
            raise RuntimeError(
                f"the gather support {support:.3g} is too small for a scene of size "
                f"{max(hi[k] - lo[k] for k in range(3)):.3g} (more than 2^30 cells per axis); use a larger --radius")
        origin = mi.Point3f(*(ops.const(mi.Float, lo[k] - support) for k in range(3)))
        inv_cell = ops.const(mi.Float, 1.0 / support)
        # About four hits per occupied cell face: a table of n/4 buckets keeps
        # collisions (which only cost time: a hit counts only in its own cell) rare.
        size = 1 << max(10, min(24, (max(n // 4, 1) - 1).bit_length()))
        mask = ops.const(mi.UInt32, size - 1)
        grid = {"origin": origin, "inv_cell": inv_cell, "mask": mask, "support": support, "n": n}
        if ops.scalar:
            return self.build_grid_scalar(store, n, grid, size)
        if n == 0:
            grid["start"] = dr.zeros(mi.UInt32, size)
            grid["count"] = dr.zeros(mi.UInt32, size)
            return grid
        idx = dr.arange(mi.UInt32, n)
        p = mi.Point3f(dr.gather(mi.Vector4f, store.buf, idx * RECORD).xyz)
        bucket = cell_hash(cell_of(p, origin, inv_cell), mask)
        path = dr.gather(mi.UInt32, store.path, idx)
        depth = dr.gather(mi.UInt32, store.depth, idx)
        key = (mi.UInt64(bucket) << 40) | (mi.UInt64(path) << 8) | mi.UInt64(depth)
        perm = dr.argsort(key)
        buf = dr.zeros(mi.Float, n * RECORD * 4)
        for k in range(RECORD):
            dr.scatter(buf, dr.gather(mi.Vector4f, store.buf, perm * RECORD + k), idx * RECORD + k)
        count = dr.zeros(mi.UInt32, size)
        dr.scatter_reduce(dr.ReduceOp.Add, count, mi.UInt32(1), bucket)
        grid["buf"] = buf
        grid["start"] = dr.prefix_sum(count)
        grid["count"] = count
        dr.eval(grid["start"], grid["count"], grid["buf"])
        return grid

    def build_grid_scalar(self, store, n, grid, size):
        origin, inv_cell, mask = grid["origin"], grid["inv_cell"], grid["mask"]
        buckets = [cell_hash(cell_of(mi.Point3f(r[0].x, r[0].y, r[0].z), origin, inv_cell), mask)
                   for r in store.buf]
        order = sorted(range(n), key=lambda j: (buckets[j], store.path[j], store.depth[j]))
        grid["buf"] = [store.buf[j] for j in order]
        count = [0] * size
        for b in buckets:
            count[b] += 1
        start, acc = [0] * size, 0
        for b in range(size):
            start[b], acc = acc, acc + count[b]
        grid["start"], grid["count"] = start, count
        return grid

    # ---- 3. eye paths and the gather ---------------------------------------
    def gather(self, grid, si, bsdf, depth_e, active):
        """Eq. 1 at the eye point si: the kernel-weighted sum over the hits in
        the 27 cells around it, one hit (or one cell lookup) per loop step."""
        ops = self.ops
        r, support = ops.const(mi.Float, self.radius), grid["support"]
        origin, inv_cell, mask = grid["origin"], grid["inv_cell"], grid["mask"]
        buf = grid["buf"]
        ctx = mi.BSDFContext(mi.TransportMode.Radiance)
        q = si.p
        ne = oriented(si.n, si.to_world(si.wi))
        c0 = cell_of(q, origin, inv_cell)
        max_depth = self.max_depth
        kernel = self.kernel
        r2 = ops.const(mi.Float, support * support)
        slab = ops.const(mi.Float, PLANE_TOLERANCE * support)

        # A purely diffuse BSDF has the same value for every photon
        # direction: sum k_r * Phi, and evaluate the BSDF once, afterwards.
        flags = bsdf.flags()
        lambertian = (mi.has_flag(flags, mi.BSDFFlags.DiffuseReflection)
                      & lnot(mi.has_flag(flags, mi.BSDFFlags.Glossy))
                      & lnot(mi.has_flag(flags, mi.BSDFFlags.DiffuseTransmission)))

        def body(k, j, end, cell, acc, active):
            fetch = active & (j >= end)
            test = active & lnot(fetch)
            # Next cell: offsets -1..1 per axis, in a fixed order.
            off = mi.Vector3i(mi.Int32(k % 3) - 1, mi.Int32((k // 3) % 3) - 1, mi.Int32(k // 9) - 1)
            c = c0 + off
            b = cell_hash(c, mask)
            s = ops.gather(mi.UInt32, grid["start"], b, fetch)
            cnt = ops.gather(mi.UInt32, grid["count"], b, fetch)
            # This hit.
            h_pd, h_w, h_n, h_phi = ops.record(buf, j, test)
            p = mi.Point3f(h_pd.x, h_pd.y, h_pd.z)
            depth = mi.UInt32(h_pd.w)
            w = mi.Vector3f(h_w.x, h_w.y, h_w.z)
            n = mi.Vector3f(h_n.x, h_n.y, h_n.z)
            phi = mi.Color3f(h_phi.x, h_phi.y, h_phi.z)
            own = cell_of(p, origin, inv_cell)
            same = (own.x == cell.x) & (own.y == cell.y) & (own.z == cell.z)
            d = p - q
            d2 = dr.squared_norm(d)
            ok = (test & same & (d2 < r2) & (dr.dot(ne, n) > NORMAL_AGREEMENT)
                  & (dr.abs(dr.dot(n, d)) <= slab) & (depth_e + depth <= max_depth))
            wo = si.to_local(w)
            cos = mi.Frame3f.cos_theta(wo)
            ok &= dr.abs(cos) > 1e-7
            glossy = ok & lnot(lambertian)
            fv = bsdf.eval(ctx, si, wo, glossy) / dr.maximum(dr.abs(cos), 1e-7)
            # Lambertian: the photon must arrive above the shading horizon.
            fv = dr.select(lambertian, dr.select(cos > 0, mi.Color3f(1), mi.Color3f(0)), fv)
            contrib = fv * phi * kernel_weight(kernel, d2, r)
            acc = dr.select(ok, acc + contrib, acc)
            j = dr.select(fetch, s, dr.select(test, j + 1, j))
            end = dr.select(fetch, s + cnt, end)
            cell = dr.select(fetch, c, cell)
            k = dr.select(fetch, k + 1, k)
            active &= (k < 27) | (j < end)
            return k, j, end, cell, acc, active

        if grid["n"] == 0:
            return mi.Color3f(0)
        state = (mi.UInt32(0), mi.UInt32(0), mi.UInt32(0), mi.Vector3i(c0), mi.Color3f(0), mi.Bool(active))
        out = dr.while_loop(state, lambda k, j, end, cell, acc, active: active, body, label="ppm_gather")
        # The diffuse value f = eval(wo = n) / cos(n) = albedo / pi.
        f_n = bsdf.eval(ctx, si, mi.Vector3f(0, 0, 1), active & lambertian)
        return dr.select(lambertian, out[4] * f_n, out[4])

    def trace_eye(self, scene, sensor, grid, size, spp):
        ops = self.ops
        state = stream_state(self.seed, STREAM_EYE)
        film = sensor.film()
        full = mi.ScalarVector2f(film.size())
        offset = mi.ScalarVector2f(film.crop_offset())
        crop = mi.ScalarVector2f(film.crop_size())
        # --size renders the crop window at another resolution.
        scale = crop / mi.ScalarVector2f(size)
        width = size[0]
        ctx_delta = mi.BSDFContext(mi.TransportMode.Radiance, mi.BSDFFlags.Delta | mi.BSDFFlags.Null)
        max_depth = min(self.max_depth, MAX_BOUNCES + 1)
        shutter, open_time = sensor.shutter_open(), sensor.shutter_open_time()

        def lane_fn(lane):
            rng = ops.rng(state, lane)
            pixel = lane // spp
            x, y = pixel % width, pixel // width
            jitter = mi.Point2f(rng.next_float32(), rng.next_float32())
            pos = (offset + (mi.Point2f(mi.Float(x), mi.Float(y)) + jitter) * scale) / full
            time = shutter + open_time * rng.next_float32()
            wavelength = rng.next_float32()
            aperture = mi.Point2f(rng.next_float32(), rng.next_float32())
            ray, weight = sensor.sample_ray(time, wavelength, pos, aperture)
            beta = mi.Color3f(weight)
            beta0 = dr.maximum(dr.max(beta), 1e-30)

            def body(ray, beta, result, depth, active, rng):
                si = scene.ray_intersect(ray, active)
                depth = depth + 1
                seen = active & (depth <= max_depth)
                result = dr.select(seen, result + beta * ops.emission(scene, si, seen), result)
                active &= si.is_valid()
                if ops.scalar and not active:
                    return ray, beta, result, depth, False, rng
                bsdf = si.bsdf(ray)
                flags = bsdf.flags()
                here = active & mi.has_flag(flags, mi.BSDFFlags.Smooth) & (depth < max_depth)
                result += beta * self.gather(grid, si, bsdf, depth, here)
                s1 = rng.next_float32()
                s2 = mi.Point2f(rng.next_float32(), rng.next_float32())
                onward = active & (mi.has_flag(flags, mi.BSDFFlags.Delta) | mi.has_flag(flags, mi.BSDFFlags.Null))
                bs, bw = bsdf.sample(ctx_delta, si, s1, s2, onward)
                beta, survive = russian_roulette(rng, beta * bw, beta0, onward & (depth >= self.rr_depth))
                active = onward & survive & (depth < max_depth) & (dr.max(beta) > 0)
                ray = si.spawn_ray(si.to_world(bs.wo))
                return ray, beta, result, depth, active, rng

            out = dr.while_loop(
                (ray, beta, mi.Color3f(0), mi.UInt32(0), mi.Bool(True), rng),
                lambda ray, beta, result, depth, active, rng: active,
                body,
                label="ppm_eye",
            )
            return out[2]

        return ops.run(lane_fn, size[0] * size[1] * spp)

    # ---- the iteration ------------------------------------------------------
    def render(self, scene, sensor=0, seed=0, spp=0, develop=True, evaluate=True, size=None):
        """One iteration; returns an RGB TensorXf of shape (height, width, 3).

        ``seed`` (mi.render's) is not used: the iteration seed is the
        ``seed`` property. ``spp`` overrides the sensor's sample count;
        ``size`` (width, height) overrides the film's crop size."""
        import time as _time

        if isinstance(sensor, int):
            sensor = scene.sensors()[sensor]
        spp = spp or sensor.sampler().sample_count()
        size = tuple(size or sensor.film().crop_size())
        # Dr.Jit launches kernels asynchronously: sync before each clock read.
        sync = (lambda: None) if self.ops.scalar else dr.sync_thread
        t0 = _time.perf_counter()
        store, n, grown = self.photon_pass(scene)
        sync()
        t1 = _time.perf_counter()
        grid = self.build_grid(scene, store, n)
        del store
        sync()
        t2 = _time.perf_counter()
        radiance = self.trace_eye(scene, sensor, grid, size, spp)
        image = self.to_image(radiance, size, spp)
        sync()
        t3 = _time.perf_counter()
        self.stats = {
            "photons": self.photons, "photon_hits": n, "buffer_grown": grown,
            "capacity": self.capacity, "eye_samples": size[0] * size[1] * spp,
            "photon_seconds": t1 - t0, "grid_seconds": t2 - t1, "eye_seconds": t3 - t2,
        }
        return image

    def to_image(self, radiance, size, spp):
        w, h = size
        if self.ops.scalar:
            import numpy as np
            a = np.array([[c[0], c[1], c[2]] for c in radiance], dtype=np.float64)
            a = a.reshape(w * h, spp, 3).mean(axis=1).reshape(h, w, 3)
            return mi.TensorXf(a.astype(np.float32))
        if spp > 1:
            radiance = mi.Color3f(*(dr.block_sum(c, spp) * (1.0 / spp) for c in radiance))
        flat = dr.ravel(radiance)
        image = mi.TensorXf(flat, shape=(h, w, 3))
        dr.eval(image)
        return image

    def aov_names(self):
        return []

    def to_string(self):
        return f"PPMDirect[radius={self.radius}, photons={self.photons}, kernel={self.kernel}]"


def register():
    mi.register_integrator("ppm_direct", lambda props: PPMDirect(props))
