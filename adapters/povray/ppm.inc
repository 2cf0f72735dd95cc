// ppm.inc: makes a POV-Ray 3.7 scene one iteration of memoryless
// progressive photon mapping (Knaus & Zwicker 2011), driven by
//
//     ppm-drive render scene.pov --backend povray --radius R1 [options]
//
// ppm-drive writes a header per iteration (passed with +HI, parsed before the
// scene) that #declares, at full double precision:
//
//   PPM_Radius        the global gather radius r_i of this iteration (Eq. 16),
//                     scene units; it shrinks as (i+alpha)/(i+1) per step (Eq. 15)
//   PPM_Seed          the iteration's seed, an integer in [0, 2^31) (exact in
//                     a POV-Ray float; seed() takes 31 bits)
//   PPM_Iteration     the 1-based iteration index
//   PPM_Photons       --photons: photons shot at each target from each light
//   PPM_PhotonSpacing sqrt(pi / PPM_Photons): the photon spacing for a target
//                     whose bounding sphere has radius 1 (see PPM_Target)
//   PPM_GatherMax     the per-point photon cap (default 8 * PPM_Photons);
//                     ppm-drive fails an iteration that stores more photons,
//                     because then the cap could shrink a gather disc (bias)
//   and each -D NAME=VALUE as `#declare NAME = VALUE;`
//
// Including this file sets the global photons block: a fixed gather radius
// PPM_Radius (a box kernel: POV-Ray sums photon power / (pi r^2)),
// `gather 0, PPM_GatherMax` and `expand_thresholds 0, 0` so the radius never
// adapts, `spacing PPM_PhotonSpacing` and `autostop PPM_Autostop` (default 0:
// stop a light's photon spiral after a full ring misses the target; -D
// PPM_Autostop=1 for targets with holes seen from the light, such as a ring).
// Do not write a photons block of your own in global_settings (it would
// reset all of the above; ppm-drive refuses such a scene): instead declare,
// before #include "ppm.inc", what the scene needs of these:
//   PPM_Jitter, PPM_MaxTraceLevel, PPM_AdcBailout  (POV-Ray's jitter,
//                     max_trace_level and adc_bailout of photons; POV-Ray's
//                     defaults when not declared)
//   PPM_Media, PPM_MediaFactor   media photons: `media PPM_Media,
//                     PPM_MediaFactor` (max steps, step factor), gathered in
//                     a sphere of radius exactly PPM_Radius3, the volume
//                     radius of Eq. 20 (--radius3; POV-Ray sums photon power
//                     / (4/3 pi r^3)). POV-Ray doubles the media radius it
//                     is given, so the photons block passes PPM_Radius3
//                     with a multiplier of 0.5 (see there)
//   PPM_Autostop      see above
//   PPM_AssumedGamma  global_settings' assumed_gamma (default 1, linear as
//                     the EXR is): POV-Ray ignores a second assumed_gamma,
//                     so a scene's own after the include has no effect
// -D PPM_Decorrelate=0 leaves the specks out of PPM_Target (every iteration
// then shoots the same photons): for measuring what the specks change.
//
// Macros
// ------
// PPM_Target(Obj)
//   Obj as a photon target whose photon distribution changes with PPM_Seed.
//   POV-Ray's photon shooting has no seed (every render is identical), so
//   averaging would remove no noise. POV-Ray aims each light's photon
//   spiral at the centre of the target's bounding box; the macro adds two
//   invisible 1e-6 specks just outside that box at seeded random offsets
//   (0 .. 0.3 x the bounding radius per axis) inside `union { ...
//   split_union off }`, which moves the centre, so the photon grid lands at
//   a new random offset on the object each iteration. The photon spacing is
//   PPM_PhotonSpacing times the target's own bounding radius, so about
//   PPM_Photons photons are shot at it from each light. Give Obj the photon
//   flags it needs (`photons { refraction on reflection on }` for glass,
//   `photons { reflection on }` for a mirror); the macro adds `target`.
//
//     #include "ppm.inc"
//     PPM_Target(
//       sphere { <0.42, -0.66, 0.28>, 0.34
//         pigment { rgbf 1 } interior { ior 1.5 }
//         photons { refraction on reflection on } } )
//
// PPM_TargetAround(Obj, LightPosition)
//   The same for a target that encloses a light (a lamp's glass), where
//   POV-Ray shoots photons in all directions at an angular spacing set by
//   the distance from the light to the target's box centre. The specks move
//   that centre and the spacing is scaled by a seeded factor in [1, 1.25),
//   so between PPM_Photons / 1.5625 and PPM_Photons photons are shot from
//   the light, on a new grid each iteration (photon power scales with the
//   spacing squared, so the image is unbiased). The light must not be a
//   child of Obj.
//
//     #declare Lamp = <0, 0.42, 0.25>;
//     light_source { Lamp, rgb 1 photons { refraction on } }
//     PPM_TargetAround(sphere { Lamp, 0.28 pigment { rgbf 1 } interior { ior 1.5 }
//                               photons { refraction on reflection on } }, Lamp)
//
// PPM_Camera(Location, LookAt, Angle)
// PPM_CameraAt(Location, LookAt)      (POV-Ray's default angle, 67.4 degrees)
//   A perspective camera (horizontal field of view Angle, degrees; square
//   pixels; up is the sky vector PPM_Sky, y unless declared: a camera that
//   looks straight down needs e.g. #declare PPM_Sky = z;) whose pixel grid is shifted by a seeded uniform
//   sub-pixel offset in [-1/2, 1/2)^2 pixels each iteration (progressive
//   antialiasing): the average of N iterations converges to the box-filtered
//   image, also in the ray-traced part, which is otherwise identical in every
//   iteration. Use it instead of a `camera { }` and render without +A.
//
//     PPM_Camera(<0, 0, 3.9>, <0, 0, 0>, 39.3)
//
//   Declaring PPM_PixelShift = <dx, dy> (pixels, +x right, +y up) fixes the
//   shift instead. POV-Ray warns that the camera vectors are not
//   perpendicular: that is intended (the window is sheared, not rotated).
//   The pixels are square unless PPM_Right (and PPM_Up, default y) are
//   declared, as a camera's `right` and `up`: then the window's height is
//   its width times vlength(PPM_Up) / vlength(PPM_Right).
//
// PPM_Shift(Location, LookAt, Sky, Right, Up, Angle)
//   The same seeded sub-pixel shift for a perspective `camera { }` of the
//   scene's own, kept as it is: put it in that block after its location,
//   look_at, sky, right, up and angle and before any transformation, with
//   the same values (POV-Ray's defaults: <0,0,0>, z, y, 1.33*x, y, and the
//   angle vlength(right) / vlength(direction) gives). It is a shear about
//   the camera's location that adds the shift to the direction vector,
//   with the axes POV-Ray's look_at computes (sky x direction, or the given
//   right where they are parallel). `ppm-drive povray-wrap` writes it.
//
//     camera { location <20, 5, 10> right 2*x look_at <0, -1, 0> angle 34
//              PPM_Shift(<20, 5, 10>, <0, -1, 0>, y, 2*x, y, 34) }
//
// PPM_Rand()
//   The next number in [0, 1) of this iteration's stream (seeded from
//   PPM_Seed), for anything else a scene wants to vary per iteration.
//
// Measured caveat: with few photons per target the mean caustic comes out
// darker at the same radius, and averaging iterations does not remove that.
// In tests/fixtures/povray/caustic.pov at r = 0.04 the photon light in the
// image (mean over seeds) was 3.9 % +- 1.3 % low at 4k photons (288 seeds;
// a first 24 read 11 % low), 1 to 2.5 % at 16k, and within 0.5 % at 64k
// and 256k (which agree); in examples/light-fixture 1.2 % low at 5k, 0.4 %
// at 20k, 0.1 % at 80k against 320k. The plain target at 240 spacings of
// 4.0k-5.7k photons read 1.4 % +- 2.7 % low, so whether the specks share
// the blame is not settled. Prefer --photons 64000 or more.

#ifndef (PPM_Included)
#declare PPM_Included = 1;
#declare PPM_Scene_Version = version;
#version 3.7;

#ifndef (PPM_Radius)
  #error "ppm.inc: PPM_Radius is not declared. Render this scene with `ppm-drive render scene.pov --backend povray`, which declares it (and PPM_Seed, PPM_Photons, ...) in a header passed with +HI."
#end
#ifndef (PPM_Seed)        #declare PPM_Seed = 0;                        #end
#ifndef (PPM_Iteration)   #declare PPM_Iteration = 1;                   #end
#ifndef (PPM_Photons)     #declare PPM_Photons = 100000;                #end
#ifndef (PPM_PhotonSpacing) #declare PPM_PhotonSpacing = sqrt(pi / PPM_Photons); #end
#ifndef (PPM_GatherMax)   #declare PPM_GatherMax = 8 * PPM_Photons;     #end
#ifndef (PPM_Autostop)    #declare PPM_Autostop = 0;                    #end
#ifndef (PPM_Radius3)     #declare PPM_Radius3 = PPM_Radius;            #end
#ifndef (PPM_Media)       #declare PPM_Media = 0;                       #end
#ifndef (PPM_MediaFactor) #declare PPM_MediaFactor = 1;                 #end
#ifndef (PPM_Decorrelate) #declare PPM_Decorrelate = 1;                 #end
#ifndef (PPM_AssumedGamma) #declare PPM_AssumedGamma = 1;               #end

// One stream for the whole scene; the macros draw from it in parse order.
#declare PPM_Stream = seed(PPM_Seed);

#macro PPM_Rand()
  rand(PPM_Stream)
#end

global_settings {
  // Linear, as the EXR output is. POV-Ray ignores an assumed_gamma of
  // the scene's own after this one (with a warning): declare
  // PPM_AssumedGamma before the include instead.
  assumed_gamma PPM_AssumedGamma
  photons {
    spacing PPM_PhotonSpacing
    // Surface photons at r_i (Eq. 16), media photons at the volume radius
    // of Eq. 20 (--radius3), both fixed. The media multiplier is 0.5
    // because POV-Ray 3.7 doubles the media gather radius after applying
    // it, also when it is given (photons.cpp, PhotonMap::setGatherOptions:
    // `if(mediaMap) minGatherRad *= 2;`), and normalises by the doubled
    // radius: with 1 here the media kernel would be 2 PPM_Radius3 wide.
    // Measured with isolated media photons: the blobs are PPM_Radius3 in
    // radius with 0.5, twice that with 1.
    radius PPM_Radius, 1, PPM_Radius3, 0.5
    gather 0, PPM_GatherMax
    expand_thresholds 0, 0
    autostop PPM_Autostop
    #if (PPM_Media > 0)
    media PPM_Media, PPM_MediaFactor
    #end
    #ifdef (PPM_Jitter)        jitter PPM_Jitter                #end
    #ifdef (PPM_MaxTraceLevel) max_trace_level PPM_MaxTraceLevel #end
    #ifdef (PPM_AdcBailout)    adc_bailout PPM_AdcBailout       #end
  }
}

// The two speck corners for Obj: just outside its bounding box, each
// axis pushed out by a seeded 0 .. 0.3 x the bounding radius.
#macro PPM_Specks(Obj)
  #declare PPM_Lo = min_extent(Obj);
  #declare PPM_Hi = max_extent(Obj);
  #declare PPM_R = vlength(PPM_Hi - PPM_Lo) / 2;
  #if (PPM_R > 1e7)
    #error "PPM_Target: the object is unbounded (a plane?): give it clipped_by or bounded_by"
  #end
  #local PPM_D = 0.3 * PPM_R;
  #local PPM_A = <PPM_Rand(), PPM_Rand(), PPM_Rand()>;
  #local PPM_B = <PPM_Rand(), PPM_Rand(), PPM_Rand()>;
  #declare PPM_SpeckLo = PPM_Lo - PPM_D * PPM_A - 1e-5;
  #declare PPM_SpeckHi = PPM_Hi + PPM_D * PPM_B + 1e-5;
#end

// Obj with the specks, as one photon target of spacing multiplier Mult.
#macro PPM_Specked(Obj, Mult)
  union {
    object { Obj }
    #if (PPM_Decorrelate)
    sphere { PPM_SpeckLo, 1e-6
      pigment { rgbt 1 } no_image no_shadow no_reflection no_radiosity
      photons { collect off } }
    sphere { PPM_SpeckHi, 1e-6
      pigment { rgbt 1 } no_image no_shadow no_reflection no_radiosity
      photons { collect off } }
    #end
    split_union off
    photons { target Mult }
  }
#end

#macro PPM_Target(Obj)
  PPM_Specks(Obj)
  // A light outside: a spiral over the bounding disc, pi R^2 / spacing^2 photons.
  PPM_Specked(Obj, PPM_R)
#end

#macro PPM_TargetAround(Obj, PPM_Light)
  PPM_Specks(Obj)
  // A light inside: POV-Ray shoots every direction at the angular spacing
  // spacing / d, d = distance from the light to the (specked) box centre,
  // so spacing 2 d sqrt(pi / M) gives 4 pi / (spacing / d)^2 = M photons.
  // The grid's orientation barely follows the moved centre (measured error
  // correlation 0.54 between iterations), so the spacing is also scaled by
  // a seeded factor in [1, 1.25): the other measured trick.
  #local PPM_Dist = vlength(PPM_Light - (PPM_SpeckLo + PPM_SpeckHi) / 2);
  #local PPM_F = 1 + 0.25 * PPM_Rand();
  PPM_Specked(Obj, 2 * PPM_Dist * PPM_F)
#end

#macro PPM_Camera(PPM_Location, PPM_LookAt, PPM_Angle)
  #ifdef (PPM_Sky) #local PPM_SkyV = PPM_Sky; #else #local PPM_SkyV = y; #end
  #if (vlength(PPM_LookAt - PPM_Location) = 0)
    #error "PPM_Camera: location and look_at are the same point"
  #end
  #local PPM_Fwd = vnormalize(PPM_LookAt - PPM_Location);
  #if (vlength(vcross(PPM_SkyV, PPM_Fwd)) < 1e-6 * vlength(PPM_SkyV))
    // (POV-Ray cuts #error messages short: keep it brief.)
    #error "PPM_Camera looks along its sky (PPM_Sky, default y): #declare PPM_Sky = z; first"
  #end
  #local PPM_RightV = vnormalize(vcross(PPM_SkyV, PPM_Fwd));
  #local PPM_UpV = vcross(PPM_Fwd, PPM_RightV);
  // Image plane at distance 1: the window is 2 tan(angle/2) wide.
  #local PPM_W = 2 * tan(radians(PPM_Angle) / 2);
  #ifdef (PPM_Right)
    #ifdef (PPM_Up) #local PPM_UpLen = vlength(PPM_Up); #else #local PPM_UpLen = 1; #end
    #local PPM_H = PPM_W * PPM_UpLen / vlength(PPM_Right);
  #else
    #local PPM_H = PPM_W * image_height / image_width;
  #end
  PPM_Offset()
  camera {
    perspective
    location PPM_Location
    direction PPM_Fwd + (PPM_Dx / image_width) * PPM_W * PPM_RightV
                      + (PPM_Dy / image_height) * PPM_H * PPM_UpV
    right PPM_W * PPM_RightV
    up PPM_H * PPM_UpV
  }
#end

// This iteration's sub-pixel offset (pixels) in PPM_Dx, PPM_Dy.
#macro PPM_Offset()
  #ifdef (PPM_PixelShift)
    #declare PPM_Dx = PPM_PixelShift.u;
    #declare PPM_Dy = PPM_PixelShift.v;
  #else
    #declare PPM_Dx = PPM_Rand() - 0.5;
    #declare PPM_Dy = PPM_Rand() - 0.5;
  #end
#end

#macro PPM_Shift(PPM_Location, PPM_LookAt, PPM_SkyV, PPM_RightS, PPM_UpS, PPM_Angle)
  #if (vlength(PPM_LookAt - PPM_Location) = 0)
    #error "PPM_Shift: location and look_at are the same point"
  #end
  #local PPM_Fwd = vnormalize(PPM_LookAt - PPM_Location);
  // POV-Ray's look_at: right = sky x direction, or the given right where
  // that vanishes; up = direction x right.
  #local PPM_C = vcross(PPM_SkyV, PPM_Fwd);
  #if (vlength(PPM_C) < 1e-9)
    #local PPM_C = PPM_RightS;
  #end
  #local PPM_RightV = vnormalize(PPM_C);
  #local PPM_UpV = vcross(PPM_Fwd, PPM_RightV);
  #local PPM_W = 2 * tan(radians(PPM_Angle) / 2);
  #local PPM_H = PPM_W * vlength(PPM_UpS) / vlength(PPM_RightS);
  PPM_Offset()
  // The direction d F gains d S, S = the shift as a vector of the window at
  // distance 1; right and up (perpendicular to F) are unchanged; the
  // location is fixed: v -> v + ((v - Location) . F) S.
  #local PPM_S = (PPM_Dx / image_width) * PPM_W * PPM_RightV
               + (PPM_Dy / image_height) * PPM_H * PPM_UpV;
  #local PPM_F = PPM_Fwd;
  #local PPM_T = -vdot(PPM_Location, PPM_F) * PPM_S;
  matrix < 1 + PPM_F.x * PPM_S.x, PPM_F.x * PPM_S.y, PPM_F.x * PPM_S.z,
           PPM_F.y * PPM_S.x, 1 + PPM_F.y * PPM_S.y, PPM_F.y * PPM_S.z,
           PPM_F.z * PPM_S.x, PPM_F.z * PPM_S.y, 1 + PPM_F.z * PPM_S.z,
           PPM_T.x, PPM_T.y, PPM_T.z >
#end

// POV-Ray's own default camera field of view: right 1.33 at direction 1.
#declare PPM_DefaultAngle = degrees(2 * atan(1.33 / 2));

#macro PPM_CameraAt(PPM_Location, PPM_LookAt)
  PPM_Camera(PPM_Location, PPM_LookAt, PPM_DefaultAngle)
#end

#version PPM_Scene_Version;
#end
