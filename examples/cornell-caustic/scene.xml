<?xml version="1.0" encoding="utf-8"?>
<!--
  cornell-caustic: the main ppm-drive example.

  A Cornell box spanning [-1, 1]^3 (open towards the camera at +z) with
  white/red/green diffuse walls, a glass sphere (dielectric, IOR 1.5 in
  vacuum, IOR 1.0) that focuses the ceiling light into a caustic on the
  floor, and a mirror sphere (perfect mirror: conductor, material "none").
  Lit by one rectangular area light just below the ceiling, facing down.

  Units: metres-ish, scene scale ~2. Mitsuba 3 XML (version 3.0.0), using
  only the subset that ppm-drive's built-in backend reads.

  Parameters (override with `mitsuba -D name=value` / mi.load_file(path, name=value)):
    res        image width = height in pixels           (default 256)
    spp        eye samples per pixel: per ppm-drive iteration, or in total for
               Mitsuba (the reference script sets its own count) (default 4)
    max_depth  longest path, Mitsuba `path` semantics,  (default -1 = infinite,
               -1 means unlimited (Russian roulette)     i.e. full global illumination)
    rr_depth   depth at which Russian roulette starts   (default 5)
-->
<scene version="3.0.0">
    <default name="res" value="256"/>
    <default name="spp" value="4"/>
    <default name="max_depth" value="-1"/>
    <default name="rr_depth" value="5"/>

    <integrator type="path">
        <integer name="max_depth" value="$max_depth"/>
        <integer name="rr_depth" value="$rr_depth"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="39.3"/>
        <string name="fov_axis" value="x"/>
        <float name="near_clip" value="0.01"/>
        <transform name="to_world">
            <lookat origin="0, 0, 3.9" target="0, 0, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="independent">
            <integer name="sample_count" value="$spp"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="$res"/>
            <integer name="height" value="$res"/>
            <rfilter type="box"/>
        </film>
    </sensor>

    <!-- Materials -->
    <bsdf type="twosided" id="white">
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.75, 0.75, 0.75"/>
        </bsdf>
    </bsdf>
    <bsdf type="twosided" id="red">
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.63, 0.065, 0.05"/>
        </bsdf>
    </bsdf>
    <bsdf type="twosided" id="green">
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.14, 0.45, 0.091"/>
        </bsdf>
    </bsdf>
    <bsdf type="dielectric" id="glass">
        <float name="int_ior" value="1.5"/>
        <float name="ext_ior" value="1.0"/>
    </bsdf>
    <bsdf type="conductor" id="mirror">
        <string name="material" value="none"/>
    </bsdf>

    <!-- Light: a 0.5 x 0.5 rectangle at y = 0.99, normal pointing down (-y). -->
    <shape type="rectangle">
        <transform name="to_world">
            <scale x="0.25" y="0.25" z="1"/>
            <rotate x="1" angle="90"/>
            <translate x="0" y="0.99" z="0"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0, 0, 0"/>
        </bsdf>
        <emitter type="area">
            <rgb name="radiance" value="18, 15, 10"/>
        </emitter>
    </shape>

    <!-- Walls: unit rectangles ([-1,1]^2, normal +z) rotated so that the front faces the interior. -->
    <!-- floor, y = -1, normal +y -->
    <shape type="rectangle">
        <transform name="to_world">
            <rotate x="1" angle="-90"/>
            <translate y="-1"/>
        </transform>
        <ref id="white"/>
    </shape>
    <!-- ceiling, y = +1, normal -y -->
    <shape type="rectangle">
        <transform name="to_world">
            <rotate x="1" angle="90"/>
            <translate y="1"/>
        </transform>
        <ref id="white"/>
    </shape>
    <!-- back wall, z = -1, normal +z -->
    <shape type="rectangle">
        <transform name="to_world">
            <translate z="-1"/>
        </transform>
        <ref id="white"/>
    </shape>
    <!-- left wall (red), x = -1, normal +x -->
    <shape type="rectangle">
        <transform name="to_world">
            <rotate y="1" angle="90"/>
            <translate x="-1"/>
        </transform>
        <ref id="red"/>
    </shape>
    <!-- right wall (green), x = +1, normal -x -->
    <shape type="rectangle">
        <transform name="to_world">
            <rotate y="1" angle="-90"/>
            <translate x="1"/>
        </transform>
        <ref id="green"/>
    </shape>

    <!-- Glass sphere resting on the floor, right-front: throws the caustic. -->
    <shape type="sphere">
        <point name="center" x="0.42" y="-0.66" z="0.28"/>
        <float name="radius" value="0.34"/>
        <ref id="glass"/>
    </shape>

    <!-- Mirror sphere resting on the floor, left-back. -->
    <shape type="sphere">
        <point name="center" x="-0.42" y="-0.66" z="-0.38"/>
        <float name="radius" value="0.34"/>
        <ref id="mirror"/>
    </shape>
</scene>
