<?xml version="1.0" encoding="utf-8"?>
<!-- Inside a diffuse sphere (reflectance 0.5, radius R) with a point light of
     intensity I at the centre, seen from the centre. With R = 1 and I = pi the
     radiance is sum_k 0.5^k = 1 everywhere; with max_depth 2 (direct light
     only) it is (0.5/pi) I / R^2. pbrt's integrator test, in Mitsuba 3 XML. -->
<scene version="3.0.0">
    <default name="max_depth" value="-1"/>
    <default name="R" value="1"/>
    <default name="I" value="3.141592653589793"/>
    <default name="res" value="32"/>
    <integrator type="path">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>
    <sensor type="perspective">
        <float name="fov" value="90"/>
        <transform name="to_world">
            <lookat origin="0, 0, 0" target="0.3, 0.2, 1" up="0, 1, 0"/>
        </transform>
        <sampler type="independent">
            <integer name="sample_count" value="1"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="$res"/>
            <integer name="height" value="$res"/>
            <rfilter type="box"/>
        </film>
    </sensor>
    <shape type="sphere">
        <float name="radius" value="$R"/>
        <boolean name="flip_normals" value="true"/>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.5"/>
        </bsdf>
    </shape>
    <emitter type="point">
        <point name="position" x="0" y="0" z="0"/>
        <rgb name="intensity" value="$I"/>
    </emitter>
</scene>
