<?xml version="1.0" encoding="utf-8"?>
<!--
  mitsuba-materials: a scene that only the mitsuba backend renders (the
  built-in backend refuses it), because it uses Mitsuba 3's own loader, BSDFs
  and emitters:

    - <path> and <include>: the materials live in parts/materials.xml;
    - roughplastic (GGX) on the floor, roughconductor (gold, Mitsuba's named
      conductor "Au", Beckmann) and a smooth glass sphere that throws a caustic;
    - a back wall whose reflectance is a wavelength <spectrum>;
    - a constant (sky) environment emitter and a rectangular area light.

  Render it with ppm-drive's mitsuba backend (see README.md next to this
  file for the command line).
  The reference for the tests is Mitsuba's own `path` integrator
  (tests/data/references/README.md).

  Parameters (set with -D name=value):
    res        image width = height in pixels          (default 128)
    spp        eye samples per pixel (per iteration)   (default 4)
    max_depth  longest path, Mitsuba `path` semantics  (default -1 = unlimited)
    rr_depth   depth at which Russian roulette starts  (default 5)
-->
<scene version="3.0.0">
    <default name="res" value="128"/>
    <default name="spp" value="4"/>
    <default name="max_depth" value="-1"/>
    <default name="rr_depth" value="5"/>

    <path value="parts"/>
    <include filename="materials.xml"/>

    <integrator type="path">
        <integer name="max_depth" value="$max_depth"/>
        <integer name="rr_depth" value="$rr_depth"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="42"/>
        <string name="fov_axis" value="x"/>
        <transform name="to_world">
            <lookat origin="0, 1.1, 3.6" target="0, -0.25, 0" up="0, 1, 0"/>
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

    <!-- A dim blue-grey sky all around. -->
    <emitter type="constant">
        <rgb name="radiance" value="0.2, 0.23, 0.3"/>
    </emitter>

    <!-- A 0.6 x 0.6 area light at y = 1.6, facing down. -->
    <shape type="rectangle">
        <transform name="to_world">
            <scale x="0.3" y="0.3"/>
            <rotate x="1" angle="90"/>
            <translate y="1.6"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0"/>
        </bsdf>
        <emitter type="area">
            <rgb name="radiance" value="36, 31, 23"/>
        </emitter>
    </shape>

    <!-- Floor, y = -1: 4 x 4, rough plastic. -->
    <shape type="rectangle">
        <transform name="to_world">
            <scale x="2" y="2"/>
            <rotate x="1" angle="-90"/>
            <translate y="-1"/>
        </transform>
        <ref id="floor"/>
    </shape>

    <!-- Back wall, z = -1.2: spectral diffuse. -->
    <shape type="rectangle">
        <transform name="to_world">
            <scale x="2" y="1.6"/>
            <translate y="0.6" z="-1.2"/>
        </transform>
        <ref id="wall"/>
    </shape>

    <!-- Gold sphere, left; glass sphere, right. -->
    <shape type="sphere">
        <point name="center" x="-0.55" y="-0.55" z="-0.2"/>
        <float name="radius" value="0.45"/>
        <ref id="gold"/>
    </shape>
    <shape type="sphere">
        <point name="center" x="0.6" y="-0.62" z="0.3"/>
        <float name="radius" value="0.38"/>
        <ref id="glass"/>
    </shape>
</scene>
