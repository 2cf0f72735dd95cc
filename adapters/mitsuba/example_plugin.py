"""An example of the contract for your own Mitsuba integrator under
ppm-drive (`--mitsuba-plugin FILE.py --mitsuba-integrator TYPE`).

    ppm-drive render scene.xml --backend mitsuba -n 32 \\
        --mitsuba-plugin adapters/mitsuba/example_plugin.py \\
        --mitsuba-integrator example_path

The contract:

1. The worker imports this file after ``mi.set_variant(...)``. Importing it
   must register the integrator TYPE with ``mi.register_integrator`` (or the
   module defines ``register()``, which the worker calls).
2. For every iteration the worker creates the integrator with exactly four
   properties, and your constructor must read all of them (Mitsuba refuses
   unread properties):
       radius     float  the global radius r_i of the iteration (Eq. 15/16)
       seed       int    the iteration's seed, in [0, 2^63)
       photons    int    photons per iteration (--photons)
       iteration  int    the 1-based iteration index
3. The worker then calls ``mi.render(scene, integrator=it, seed=seed % 2**32)``
   and writes the returned RGB(A) image, of the film's size. Each iteration
   must depend only on these values: the driver averages the images, so
   they must be independent estimates (a new seed, new random numbers).

This example wraps an existing pipeline: Mitsuba's own `path` integrator,
seeded per iteration. A path tracer has no gather radius, so it ignores
`radius`; the average of its iterations converges to the path-traced image.
A photon mapper of your own would use `radius` for its range queries and
`photons` for the photons it emits (see ppm_direct.py for one).
"""

import mitsuba as mi


class ExamplePath(mi.SamplingIntegrator):
    def __init__(self, props):
        super().__init__(props)
        self.radius = props["radius"]
        self.seed = props["seed"]
        self.photons = props["photons"]
        self.iteration = props["iteration"]
        self.inner = mi.load_dict({"type": "path"})

    def render(self, scene, sensor=0, seed=0, spp=0, develop=True, evaluate=True):
        # One independent estimate per iteration: the seed decides the samples.
        return self.inner.render(scene, sensor, seed=self.seed % (1 << 32), spp=spp,
                                 develop=develop, evaluate=evaluate)

    def to_string(self):
        return f"ExamplePath[iteration={self.iteration}, seed={self.seed}]"


mi.register_integrator("example_path", lambda props: ExamplePath(props))
