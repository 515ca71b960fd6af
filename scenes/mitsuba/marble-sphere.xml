<?xml version="1.0" encoding="utf-8"?>
<!-- A translucent sphere on a diffuse floor under a disk light, a point, a spot and a dim sky.
     Its hand-written tricut twin is marble-sphere-twin.toml; tricut's own settings (VPL and
     irradiance counts, method) are in marble-sphere.tricut.toml beside this file. -->
<scene version="3.0.0">
    <default name="radius" value="0.5"/>
    <default name="spp" value="4"/>

    <integrator type="volpath"/>

    <sensor type="perspective">
        <string name="fov_axis" value="y"/>
        <float name="fov" value="30"/>
        <transform name="to_world">
            <lookat origin="0, 1.2, 4" target="0, 0.5, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="independent">
            <integer name="sample_count" value="$spp"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="96"/>
            <integer name="height" value="72"/>
            <rfilter type="box"/>
        </film>
    </sensor>

    <bsdf type="diffuse" id="floor">
        <rgb name="reflectance" value="0.6, 0.6, 0.6"/>
    </bsdf>
    <bsdf type="dielectric" id="marble">
        <float name="int_ior" value="1.5"/>
        <float name="ext_ior" value="1"/>
    </bsdf>
    <!-- sigma_s' = albedo sigma_t (1 - g) = [0.875, 0.9375, 0.75], sigma_a = (1 - albedo) sigma_t
         = [0.25, 0.625, 1.5] per mm; scale 4: a scene unit is 4 mm. -->
    <medium type="homogeneous" id="marble-medium">
        <rgb name="sigma_t" value="2, 2.5, 3"/>
        <rgb name="albedo" value="0.875, 0.75, 0.5"/>
        <float name="scale" value="4"/>
        <phase type="hg">
            <float name="g" value="0.5"/>
        </phase>
    </medium>

    <shape type="sphere">
        <point name="center" x="0" y="0.5" z="0"/>
        <float name="radius" value="$radius"/>
        <ref id="marble"/>
        <ref name="interior" id="marble-medium"/>
    </shape>

    <shape type="rectangle">
        <transform name="to_world">
            <scale value="3"/>
            <rotate x="1" angle="-90"/>
        </transform>
        <ref id="floor"/>
    </shape>

    <shape type="disk">
        <transform name="to_world">
            <scale value="0.5"/>
            <rotate x="1" angle="90"/>
            <translate x="0" y="2.5" z="0"/>
        </transform>
        <emitter type="area">
            <rgb name="radiance" value="8, 8, 7"/>
        </emitter>
    </shape>

    <emitter type="point">
        <point name="position" value="1.5, 2, 1"/>
        <rgb name="intensity" value="3, 3, 3"/>
    </emitter>
    <emitter type="spot">
        <transform name="to_world">
            <lookat origin="-1.5, 2, 1" target="0, 0.5, 0"/>
        </transform>
        <float name="cutoff_angle" value="25"/>
        <float name="beam_width" value="25"/>
        <rgb name="intensity" value="4, 4, 4"/>
    </emitter>
    <emitter type="constant">
        <rgb name="radiance" value="0.05, 0.05, 0.06"/>
    </emitter>
</scene>
