<mujoco>
    <!-- cube_to_bin, end-effector (mocap) control for scripted demonstrations. -->
    <include file="scene.xml"/>
    <include file="vx300s_dependencies.xml"/>
    <worldbody>
        <include file="vx300s_left.xml"/>
        <include file="vx300s_right.xml"/>
    </worldbody>
    <include file="aloha_mocap.xml"/>
    <include file="red_cube.xml"/>
    <include file="cube_to_bin_objects.xml"/>
</mujoco>
