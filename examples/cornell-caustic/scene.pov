// cornell-caustic for POV-Ray 3.7: the room of scene.xml as closely as
// POV-Ray allows, rendered by
//
//   ppm-drive render examples/cornell-caustic/scene.pov --backend povray \
//       --radius 0.03 -n 20 --preview result-povray.png
//
// (256x256 by default, 100k photons per target per iteration.)
//
// The Cornell box spans [-1, 1]^3 with white/red/green diffuse walls, a glass
// sphere (IOR 1.5) that focuses the ceiling light into a caustic on the floor,
// and a mirror sphere. POV-Ray is left-handed, so z is negated against
// scene.xml: the camera sits at z = -3.9 looking at +z and the open side
// faces it; the image is the same (red wall on the left).
//
// What differs from scene.xml, because POV-Ray cannot do it:
// - The 0.5 x 0.5 area light (radiance 18, 15, 10, facing down) is a 5 x 5
//   area spotlight with a cosine falloff (tightness 1, a Lambertian
//   emitter) and 1/d^2 attenuation (fade_power 2 with a small
//   fade_distance, POV-Ray's 2/(1 + (d/f)^2) ~ 2 f^2/d^2). Its colour is
//   I / (2 pi f^2), I = radiance x area, so that a diffuse surface of
//   albedo rho (POV-Ray has no 1/pi in `diffuse`) reflects rho I cos / (pi d^2),
//   as in Mitsuba. A thin emissive box shows the light itself.
// - Only caustic photons (light -> glass or mirror -> diffuse) are photon
//   mapped; direct light is ray traced, and there is no diffuse
//   interreflection (POV-Ray's radiosity is off: it is not photon mapping).
//
// Scene parameters (-D NAME=VALUE): none needed; the image size is --size.
#version 3.7;
#include "ppm.inc"

global_settings { max_trace_level 12 }
#default { finish { ambient 0 diffuse 1 specular 0 } }

PPM_Camera(<0, 0, -3.9>, <0, 0, 0>, 39.3)

#declare Fade = 0.01;
#declare Power = <18, 15, 10> * 0.25 / (2 * pi * Fade * Fade);
light_source {
  <0, 0.985, 0>, rgb Power
  spotlight point_at <0, -1, 0> radius 89.9 falloff 90 tightness 1
  area_light <0.5, 0, 0>, <0, 0, 0.5>, 5, 5
  fade_distance Fade fade_power 2
  photons { refraction on reflection on area_light }
}
box { <-0.25, 0.99, -0.25>, <0.25, 0.995, 0.25>
  pigment { rgb <18, 15, 10> } finish { emission 1 diffuse 0 }
  no_shadow photons { collect off } }

#declare White = pigment { rgb <0.75, 0.75, 0.75> }
box { <-1, -1.01, -1>, <1, -1, 1> pigment { White } }            // floor
box { <-1, 1, -1>, <1, 1.01, 1> pigment { White } }              // ceiling
box { <-1, -1, 1>, <1, 1, 1.01> pigment { White } }              // back wall
box { <-1.01, -1, -1>, <-1, 1, 1> pigment { rgb <0.63, 0.065, 0.05> } } // left, red
box { <1, -1, -1>, <1.01, 1, 1> pigment { rgb <0.14, 0.45, 0.091> } }   // right, green

// Glass sphere resting on the floor, right-front: throws the caustic.
PPM_Target(
  sphere { <0.42, -0.66, -0.28>, 0.34
    pigment { rgbf 1 }
    finish { diffuse 0 reflection { 0, 1 fresnel on } conserve_energy }
    interior { ior 1.5 }
    photons { refraction on reflection on } })

// Mirror sphere resting on the floor, left-back.
PPM_Target(
  sphere { <-0.42, -0.66, 0.38>, 0.34
    pigment { rgb 0 }
    finish { diffuse 0 reflection 1 }
    photons { reflection on } })
