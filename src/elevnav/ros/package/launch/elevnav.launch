<launch>
  <!-- elevnav's node: roslaunch elevnav elevnav.launch model:=/path/model.zip door:="x y yaw"
       (sim:=true also starts elevnav's simulator, lockstep, people from the simulated lidar) -->
  <arg name="model" />
  <arg name="door" default="0 0 1.5707963267948966" />
  <arg name="people" default="scan" />
  <arg name="sim" default="false" />
  <arg name="humans" default="4" />
  <arg name="episodes" default="10" />
  <arg name="out" default="/tmp/elevnav-ros-sim.json" />
  <arg name="extra" default="" />
  <arg name="lockstep" value="--lockstep" if="$(arg sim)" />
  <arg name="lockstep" value="" unless="$(arg sim)" />
  <node pkg="elevnav" type="elevnav_node" name="elevnav" output="screen" required="true"
        args="$(arg model) --door $(arg door) --people $(arg people) $(arg lockstep) $(arg extra)" />
  <node if="$(arg sim)" pkg="elevnav" type="elevnav_node" name="elevnav_sim" output="screen"
        required="true"
        args="sim $(arg model) --door $(arg door) --sense lidar --humans $(arg humans) --episodes $(arg episodes) --out $(arg out)" />
</launch>
