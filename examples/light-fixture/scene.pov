// light-fixture for POV-Ray 3.7: the room of scene.xml, lit only through
// glass, rendered by
//
//   ppm-drive render examples/light-fixture/scene.pov --backend povray \
//       --radius 0.05 -n 20 --preview result-povray.png
//
// A closed diffuse room [-1, 1]^3 with a pendant lamp: a small emitter inside
// a solid glass ball (IOR 1.5, radius 0.28) hanging on a cord. POV-Ray gives
// a refracting photon target a black shadow, so the room is lit only by the
// photons that cross the glass: every pixel of the room is photon mapped
// (paths light -> glass -> diffuse). POV-Ray is left-handed, so z is
// negated against scene.xml.
//
// What differs from scene.xml, because POV-Ray cannot do it:
// - The emitting sphere (radius 0.14, radiance 12, 10.4, 8) is a point
//   light at its centre with 1/d^2 fade (see ../cornell-caustic/scene.pov)
//   and intensity radiance x pi a^2, shown by a `looks_like` sphere.
// - No diffuse interreflection: only light -> glass -> diffuse paths.
//
#version 3.7;
#include "ppm.inc"

global_settings { max_trace_level 12 }
#default { finish { ambient 0 diffuse 1 specular 0 } }

PPM_Camera(<0.3, -0.3, -0.95>, <-0.1, -0.05, 1>, 72)

#declare Centre = <0, 0.42, 0.25>;
#declare Fade = 0.01;
#declare Power = <12, 10.4, 8> * pi * 0.14 * 0.14 / (2 * pi * Fade * Fade);

light_source {
  Centre, rgb Power
  fade_distance Fade fade_power 2
  looks_like { sphere { 0, 0.14 pigment { rgb <12, 10.4, 8> / 2.25 } finish { emission 1 diffuse 0 } } }
  photons { refraction on reflection on }
}
// The light is inside the glass: PPM_TargetAround spaces the photons over
// all directions (about --photons of them) and moves the grid per seed.
PPM_TargetAround(
  sphere { Centre, 0.28
    pigment { rgbf 1 }
    finish { diffuse 0 reflection { 0, 1 fresnel on } conserve_energy }
    interior { ior 1.5 }
    photons { refraction on reflection on } },
  Centre)

box { <-1, -1.01, -1>, <1, -1, 1> pigment { rgb <0.55, 0.42, 0.30> } }     // floor
box { <-1, 1, -1>, <1, 1.01, 1> pigment { rgb <0.72, 0.72, 0.70> } }       // ceiling
box { <-1, -1, 1>, <1, 1, 1.01> pigment { rgb <0.72, 0.72, 0.70> } }       // back wall
box { <-1, -1, -1.01>, <1, 1, -1> pigment { rgb <0.72, 0.72, 0.70> } }     // front wall
box { <-1.01, -1, -1>, <-1, 1, 1> pigment { rgb <0.15, 0.40, 0.45> } }     // left, accent
box { <1, -1, -1>, <1.01, 1, 1> pigment { rgb <0.72, 0.72, 0.70> } }       // right
box { <-0.01, 0.71, 0.24>, <0.01, 1, 0.26> pigment { rgb 0.05 } }          // cord
box { <-0.3, -0.2, -0.3>, <0.3, 0.2, 0.3> pigment { rgb <0.70, 0.30, 0.10> }
  rotate -30 * y translate <-0.35, -0.8, 0.45> }                           // low box
