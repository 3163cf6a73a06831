<!-- A tiny Sionna RT / Mitsuba 3 scene: a ground plane and one concrete hall with a glass
     kiosk. Loaded through scene.toml beside it; the subset read is listed in the docs of
     skysense_sim::scene::mitsuba. -->
<scene version="2.1.0">
    <!-- Rendering-only elements are ignored. -->
    <integrator type="path">
        <integer name="max_depth" value="12"/>
    </integrator>

    <!-- Sionna 0.x style: an ordinary bsdf whose id names the ITU material. -->
    <bsdf type="twosided" id="mat-itu_medium_dry_ground">
        <bsdf type="diffuse">
            <rgb value="0.8 0.6 0.4" name="reflectance"/>
        </bsdf>
    </bsdf>
    <!-- Sionna 1.x style: the ITU material by its type string. -->
    <bsdf type="itu-radio-material" id="concrete-wall">
        <string name="type" value="concrete"/>
        <float name="thickness" value="0.2"/>
    </bsdf>

    <shape type="ply" id="mesh-ground">
        <string name="filename" value="meshes/ground.ply"/>
        <boolean name="face_normals" value="true"/>
        <transform name="to_world">
            <scale value="300"/>
        </transform>
        <ref id="mat-itu_medium_dry_ground" name="bsdf"/>
    </shape>
    <shape type="ply" id="mesh-hall">
        <string name="filename" value="meshes/hall.ply"/>
        <transform name="to_world">
            <scale x="20" y="10" z="12"/>
            <translate x="30" y="20" z="0"/>
        </transform>
        <ref id="concrete-wall"/>
    </shape>
    <shape type="ply" id="mesh-kiosk">
        <string name="filename" value="meshes/hall.ply"/>
        <transform name="to_world">
            <matrix value="4 0 0 -40  0 4 0 30  0 0 3 0  0 0 0 1"/>
        </transform>
        <bsdf type="diffuse" id="mat-itu_glass"/>
    </shape>
</scene>
