<?xml version="1.0" encoding="utf-8"?>
<!--
  dof-glossy: stochastic progressive photon mapping (paper Sec. 4.3).

  The Cornell box of examples/cornell-caustic seen through a thin lens
  focused on the glass sphere in the middle: the red sphere in front and
  the rough gold sphere behind are out of focus. The floor is a glossy
  GGX rough plastic over a checkerboard, the back wall a tiled bitmap
  (tiles.png, 64x64 sRGB). Everything sampled per pixel (the lens, the
  glossy lobes, antialiasing) gets a new sample every iteration, so it all
  converges like the photon density estimate itself.

  Mitsuba 3 XML (version 3.0.0): the same file renders in Mitsuba 3.

  Parameters (-D name=value):
    res        image width = height in pixels           (default 256)
    spp        eye samples per pixel per iteration      (default 4)
    aperture   lens aperture radius                     (default 0.08)
    max_depth  longest path, Mitsuba `path` semantics   (default -1, unlimited)
    rr_depth   depth at which Russian roulette starts   (default 5)
-->
<scene version="3.0.0">
    <default name="res" value="256"/>
    <default name="spp" value="4"/>
    <default name="aperture" value="0.08"/>
    <default name="max_depth" value="-1"/>
    <default name="rr_depth" value="5"/>

    <integrator type="path">
        <integer name="max_depth" value="$max_depth"/>
        <integer name="rr_depth" value="$rr_depth"/>
    </integrator>

    <sensor type="thinlens">
        <float name="fov" value="39.3"/>
        <string name="fov_axis" value="x"/>
        <float name="near_clip" value="0.01"/>
        <float name="aperture_radius" value="$aperture"/>
        <!-- the glass sphere's centre is 4.0 from the lens -->
        <float name="focus_distance" value="4.0"/>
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
    <bsdf type="roughplastic" id="glossy-floor">
        <string name="distribution" value="ggx"/>
        <float name="alpha" value="0.15"/>
        <texture type="checkerboard" name="diffuse_reflectance">
            <rgb name="color0" value="0.7, 0.7, 0.65"/>
            <rgb name="color1" value="0.2, 0.2, 0.25"/>
            <transform name="to_uv">
                <scale x="4" y="4"/>
            </transform>
        </texture>
    </bsdf>
    <bsdf type="diffuse" id="tiles">
        <texture type="bitmap" name="reflectance">
            <string name="filename" value="tiles.png"/>
            <transform name="to_uv">
                <scale x="2" y="2"/>
            </transform>
        </texture>
    </bsdf>

    <!-- Light: a 0.5 x 0.5 rectangle at y = 0.99, facing down. -->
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

    <!-- Walls: unit rectangles ([-1,1]^2, normal +z) turned to face the inside. -->
    <shape type="rectangle">  <!-- floor, y = -1 -->
        <transform name="to_world">
            <rotate x="1" angle="-90"/>
            <translate y="-1"/>
        </transform>
        <ref id="glossy-floor"/>
    </shape>
    <shape type="rectangle">  <!-- ceiling, y = +1 -->
        <transform name="to_world">
            <rotate x="1" angle="90"/>
            <translate y="1"/>
        </transform>
        <ref id="white"/>
    </shape>
    <shape type="rectangle">  <!-- back wall, z = -1 -->
        <transform name="to_world">
            <translate z="-1"/>
        </transform>
        <ref id="tiles"/>
    </shape>
    <shape type="rectangle">  <!-- left wall, x = -1 -->
        <transform name="to_world">
            <rotate y="1" angle="90"/>
            <translate x="-1"/>
        </transform>
        <ref id="red"/>
    </shape>
    <shape type="rectangle">  <!-- right wall, x = +1 -->
        <transform name="to_world">
            <rotate y="1" angle="-90"/>
            <translate x="1"/>
        </transform>
        <ref id="green"/>
    </shape>

    <!-- In front, out of focus: a diffuse sphere. -->
    <shape type="sphere">
        <point name="center" x="0.5" y="-0.7" z="0.6"/>
        <float name="radius" value="0.3"/>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.7, 0.15, 0.1"/>
        </bsdf>
    </shape>
    <!-- In focus: a glass sphere throwing a caustic on the glossy floor. -->
    <shape type="sphere">
        <point name="center" x="-0.05" y="-0.65" z="-0.1"/>
        <float name="radius" value="0.35"/>
        <bsdf type="dielectric">
            <float name="int_ior" value="1.5"/>
            <float name="ext_ior" value="1.0"/>
        </bsdf>
    </shape>
    <!-- Behind, out of focus: rough gold. -->
    <shape type="sphere">
        <point name="center" x="-0.55" y="-0.7" z="-0.65"/>
        <float name="radius" value="0.3"/>
        <bsdf type="roughconductor">
            <string name="distribution" value="ggx"/>
            <float name="alpha" value="0.2"/>
            <string name="material" value="Au"/>
        </bsdf>
    </shape>
</scene>
