<?xml version="1.0" encoding="utf-8"?>
<!-- The materials of ../scene.xml, pulled in with <path value="parts"/> and <include>. -->
<scene version="3.0.0">
    <bsdf type="roughplastic" id="floor">
        <string name="distribution" value="ggx"/>
        <float name="alpha" value="0.25"/>
        <rgb name="diffuse_reflectance" value="0.45, 0.42, 0.38"/>
    </bsdf>

    <bsdf type="twosided" id="wall">
        <bsdf type="diffuse">
            <!-- A reflectance spectrum in nm:value pairs (upsampled to RGB in *_rgb variants). -->
            <spectrum name="reflectance" value="400:0.15, 450:0.2, 500:0.45, 550:0.6, 600:0.55, 650:0.4, 700:0.35"/>
        </bsdf>
    </bsdf>

    <bsdf type="roughconductor" id="gold">
        <string name="material" value="Au"/>
        <string name="distribution" value="beckmann"/>
        <float name="alpha" value="0.2"/>
    </bsdf>

    <bsdf type="dielectric" id="glass">
        <float name="int_ior" value="1.5"/>
        <float name="ext_ior" value="1.0"/>
    </bsdf>
</scene>
