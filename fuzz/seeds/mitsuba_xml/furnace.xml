<?xml version="1.0" encoding="utf-8"?>
<!-- A white furnace: inside an emitting sphere (radiance 1, emitting inwards)
     of diffuse reflectance 0.8, the radiance is L_e / (1 - a) = 5. -->
<scene version="3.0.0">
    <integrator type="path"/>
    <sensor type="perspective">
        <float name="fov" value="70"/>
        <transform name="to_world">
            <lookat origin="0.1, 0, 0" target="0, 1, 0.3" up="0, 0, 1"/>
        </transform>
        <sampler type="independent">
            <integer name="sample_count" value="1"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="32"/>
            <integer name="height" value="32"/>
            <rfilter type="box"/>
        </film>
    </sensor>
    <shape type="sphere">
        <float name="radius" value="1.5"/>
        <boolean name="flip_normals" value="true"/>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.8"/>
        </bsdf>
        <emitter type="area">
            <rgb name="radiance" value="1"/>
        </emitter>
    </shape>
</scene>
