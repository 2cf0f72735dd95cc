<?xml version="1.0" encoding="utf-8"?>
<!--
  light-fixture: the motivating case of photon mapping.

  A closed diffuse room [-1, 1]^3 with a pendant lamp: a small emitting
  sphere (area light, radius 0.14) embedded in a solid glass ball
  (dielectric, IOR 1.5, radius 0.28) hanging on a cord below the ceiling.
  Every light path from the emitter to the room crosses the glass, so the
  room is lit only by caustics (L S+ D ... paths): a path tracer cannot
  connect to the emitter through the glass and must hit it by chance,
  while a photon mapper handles it naturally.

  The emitter sits inside the glass, so it emits into the glass (IOR 1.5);
  its apparent radiance through the glass is radiance / 1.5^2 (times
  Fresnel transmittance). Its own BSDF is black.

  Mitsuba 3 XML (version 3.0.0), the subset ppm-drive's built-in backend reads.

  Parameters (override with `mitsuba -D name=value` / mi.load_file(path, name=value)):
    res        image width = height in pixels           (default 256)
    spp        eye samples per pixel: per ppm-drive iteration, or in total for
               Mitsuba (the reference script sets its own count) (default 4)
    max_depth  longest path, Mitsuba `path` semantics   (default -1 = infinite)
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
        <float name="fov" value="72"/>
        <string name="fov_axis" value="x"/>
        <float name="near_clip" value="0.01"/>
        <transform name="to_world">
            <lookat origin="0.3, -0.3, 0.95" target="-0.1, -0.05, -1" up="0, 1, 0"/>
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
    <bsdf type="twosided" id="wall">
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.72, 0.72, 0.70"/>
        </bsdf>
    </bsdf>
    <bsdf type="twosided" id="floor">
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.55, 0.42, 0.30"/>
        </bsdf>
    </bsdf>
    <bsdf type="twosided" id="accent">
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.15, 0.40, 0.45"/>
        </bsdf>
    </bsdf>
    <bsdf type="twosided" id="box">
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.70, 0.30, 0.10"/>
        </bsdf>
    </bsdf>
    <bsdf type="twosided" id="cord">
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.05, 0.05, 0.05"/>
        </bsdf>
    </bsdf>
    <bsdf type="dielectric" id="glass">
        <float name="int_ior" value="1.5"/>
        <float name="ext_ior" value="1.0"/>
    </bsdf>

    <!-- The room: six unit rectangles ([-1,1]^2, normal +z), fronts facing inwards. -->
    <!-- floor, y = -1, normal +y -->
    <shape type="rectangle">
        <transform name="to_world">
            <rotate x="1" angle="-90"/>
            <translate y="-1"/>
        </transform>
        <ref id="floor"/>
    </shape>
    <!-- ceiling, y = +1, normal -y -->
    <shape type="rectangle">
        <transform name="to_world">
            <rotate x="1" angle="90"/>
            <translate y="1"/>
        </transform>
        <ref id="wall"/>
    </shape>
    <!-- back wall, z = -1, normal +z -->
    <shape type="rectangle">
        <transform name="to_world">
            <translate z="-1"/>
        </transform>
        <ref id="wall"/>
    </shape>
    <!-- front wall (behind the camera), z = +1, normal -z -->
    <shape type="rectangle">
        <transform name="to_world">
            <rotate y="1" angle="180"/>
            <translate z="1"/>
        </transform>
        <ref id="wall"/>
    </shape>
    <!-- left wall (accent colour), x = -1, normal +x -->
    <shape type="rectangle">
        <transform name="to_world">
            <rotate y="1" angle="90"/>
            <translate x="-1"/>
        </transform>
        <ref id="accent"/>
    </shape>
    <!-- right wall, x = +1, normal -x -->
    <shape type="rectangle">
        <transform name="to_world">
            <rotate y="1" angle="-90"/>
            <translate x="1"/>
        </transform>
        <ref id="wall"/>
    </shape>

    <!-- The lamp: glass ball with an emitting core, hanging on a cord. -->
    <shape type="sphere">
        <point name="center" x="0" y="0.42" z="-0.25"/>
        <float name="radius" value="0.28"/>
        <ref id="glass"/>
    </shape>
    <shape type="sphere">
        <point name="center" x="0" y="0.42" z="-0.25"/>
        <float name="radius" value="0.14"/>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0, 0, 0"/>
        </bsdf>
        <emitter type="area">
            <rgb name="radiance" value="12, 10.4, 8"/>
        </emitter>
    </shape>
    <!-- cord: 0.02 x 0.29 x 0.02 box from the ceiling down to just above the ball -->
    <shape type="cube">
        <transform name="to_world">
            <scale x="0.01" y="0.145" z="0.01"/>
            <translate x="0" y="0.855" z="-0.25"/>
        </transform>
        <ref id="cord"/>
    </shape>

    <!-- A low box on the floor below the lamp, turned by 30 degrees. -->
    <shape type="cube">
        <transform name="to_world">
            <scale x="0.3" y="0.2" z="0.3"/>
            <rotate y="1" angle="30"/>
            <translate x="-0.35" y="-0.8" z="-0.45"/>
        </transform>
        <ref id="box"/>
    </shape>
</scene>
