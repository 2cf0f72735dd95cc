<?xml version="1.0" encoding="utf-8"?>
<!--
  fog-caustic: a volumetric caustic (the paper's Sec. 4.2 and Fig. 12).

  A beam from a disk light in a black tube above a box of fog shines
  down on a glass sphere (IOR 1.5) inside it; the sphere focuses the beam into a bright cone in the fog and
  a caustic on the floor. The fog is a `homogeneous` medium (grey
  extinction 0.35 per unit, albedo 0.9, Henyey-Greenstein g = 0.3) inside a
  cube with a `null` BSDF; the sphere's exterior is the fog, its interior
  vacuum. The camera and the light are outside the fog, in vacuum.

  Units: metres-ish, the fog box spans [-1.2, 1.2] x [0, 2] x [-1.2, 1.2].
  Mitsuba 3 XML (version 3.0.0); render a reference with Mitsuba's
  `volpath` (`ppm-drive reference` picks it for scenes with media).

  Parameters:
    res        image width = height in pixels           (default 256)
    spp        eye samples per pixel per iteration     (default 4)
    max_depth  longest path (-1: unlimited)             (default -1)
    rr_depth   depth at which Russian roulette starts   (default 5)
    sigma_t    the fog's extinction per unit            (default 0.35)
    radiance   the light's radiance                     (default 30)
-->
<scene version="3.0.0">
    <default name="res" value="256"/>
    <default name="spp" value="4"/>
    <default name="max_depth" value="-1"/>
    <default name="rr_depth" value="5"/>
    <default name="sigma_t" value="0.35"/>
    <default name="radiance" value="30"/>

    <integrator type="volpath">
        <integer name="max_depth" value="$max_depth"/>
        <integer name="rr_depth" value="$rr_depth"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="42"/>
        <string name="fov_axis" value="x"/>
        <transform name="to_world">
            <lookat origin="0, 1.1, 4.6" target="0, 0.85, 0" up="0, 1, 0"/>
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

    <medium type="homogeneous" id="fog">
        <float name="sigma_t" value="$sigma_t"/>
        <rgb name="albedo" value="0.9, 0.9, 0.9"/>
        <phase type="hg">
            <float name="g" value="0.3"/>
        </phase>
    </medium>

    <!-- The fog's boundary: light passes it unchanged. -->
    <shape type="cube">
        <transform name="to_world">
            <scale x="1.2" y="1" z="1.2"/>
            <translate y="1"/>
        </transform>
        <bsdf type="null"/>
        <ref name="interior" id="fog"/>
    </shape>

    <!-- Floor (wider than the fog) and back wall, diffuse. -->
    <shape type="rectangle">
        <transform name="to_world">
            <scale x="3" y="3"/>
            <rotate x="1" angle="-90"/>
            <translate y="0.0005"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.7, 0.7, 0.7"/>
        </bsdf>
    </shape>
    <shape type="rectangle">
        <transform name="to_world">
            <scale x="3" y="2"/>
            <translate y="2" z="-1.1"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.55, 0.5, 0.45"/>
        </bsdf>
    </shape>

    <!-- The glass sphere, in the fog. -->
    <shape type="sphere">
        <point name="center" x="0" y="1.0" z="0"/>
        <float name="radius" value="0.4"/>
        <bsdf type="dielectric">
            <float name="int_ior" value="1.5"/>
            <float name="ext_ior" value="1.0"/>
        </bsdf>
        <ref name="exterior" id="fog"/>
    </shape>

    <!-- The light: a disk facing down above the fog, in a black tube
         that narrows its light to a beam (an area light, not a spot, so
         that Mitsuba's path tracer can find the caustic paths for the
         reference). -->
    <shape type="disk">
        <transform name="to_world">
            <scale x="0.25" y="0.25"/>
            <rotate x="1" angle="90"/>
            <translate y="3.0"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0, 0, 0"/>
        </bsdf>
        <emitter type="area">
            <rgb name="radiance" value="$radiance"/>
        </emitter>
    </shape>
    <shape type="cylinder">
        <point name="p0" x="0" y="2.5" z="0"/>
        <point name="p1" x="0" y="3.01" z="0"/>
        <float name="radius" value="0.251"/>
        <bsdf type="twosided">
            <bsdf type="diffuse">
                <rgb name="reflectance" value="0, 0, 0"/>
            </bsdf>
        </bsdf>
    </shape>
</scene>
