<mujoco>
    <!-- stack_cube, joint-position control: gym-aloha's scene and arms (included from its assets), our objects. -->
    <include file="scene.xml"/>
    <include file="vx300s_dependencies.xml"/>
    <worldbody>
        <include file="vx300s_left.xml"/>
        <include file="vx300s_right.xml"/>
    </worldbody>
    <include file="red_cube.xml"/>
    <include file="stack_cube_objects.xml"/>
    <include file="aloha_joint_actuators.xml"/>
</mujoco>
