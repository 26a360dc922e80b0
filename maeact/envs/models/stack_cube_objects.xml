<mujocoinclude>
    <!-- stack_cube: the red cube (red_cube.xml) goes on top of a larger blue cube. -->
    <worldbody>
        <body name="blue_box" pos="-0.1 0.5 0.05">
            <joint name="blue_box_joint" type="free" frictionloss="0.01"/>
            <inertial pos="0 0 0" mass="0.1" diaginertia="0.002 0.002 0.002"/>
            <geom condim="4" solimp="2 1 0.01" solref="0.01 1" friction="1 0.005 0.0001" pos="0 0 0" size="0.025 0.025 0.025" type="box" name="blue_box" rgba="0 0.3 1 1"/>
        </body>
    </worldbody>
</mujocoinclude>
