<mujocoinclude>
    <!-- cube_to_bin: an open box (floor + 4 walls; inner 0.10 x 0.10 m, walls 0.04 m high) for the red cube.
         The body frame is the centre of the floor's underside. -->
    <worldbody>
        <body name="bin" pos="-0.1 0.5 0.01">
            <joint name="bin_joint" type="free" frictionloss="0.01"/>
            <inertial pos="0 0 0.01" mass="0.2" diaginertia="0.002 0.002 0.002"/>
            <geom condim="4" solimp="2 1 0.01" solref="0.01 1" friction="1 0.005 0.0001" type="box" name="bin_floor" pos="0 0 0.003" size="0.054 0.054 0.003" rgba="0.1 0.6 0.2 1"/>
            <geom condim="4" solimp="2 1 0.01" solref="0.01 1" friction="1 0.005 0.0001" type="box" name="bin_wall-1" pos="0.052 0 0.023" size="0.002 0.054 0.017" rgba="0.1 0.6 0.2 1"/>
            <geom condim="4" solimp="2 1 0.01" solref="0.01 1" friction="1 0.005 0.0001" type="box" name="bin_wall-2" pos="-0.052 0 0.023" size="0.002 0.054 0.017" rgba="0.1 0.6 0.2 1"/>
            <geom condim="4" solimp="2 1 0.01" solref="0.01 1" friction="1 0.005 0.0001" type="box" name="bin_wall-3" pos="0 0.052 0.023" size="0.05 0.002 0.017" rgba="0.1 0.6 0.2 1"/>
            <geom condim="4" solimp="2 1 0.01" solref="0.01 1" friction="1 0.005 0.0001" type="box" name="bin_wall-4" pos="0 -0.052 0.023" size="0.05 0.002 0.017" rgba="0.1 0.6 0.2 1"/>
        </body>
    </worldbody>
</mujocoinclude>
