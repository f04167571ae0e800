<?xml version="1.0"?>
<robot name="panda_design">
  <!-- optdesign export of 'panda' with design x_G=-0.0405471, y_G=0.00862433, z_G=0.0563675. Joints: the DH rows of robots/panda.toml (the study's kinematics). Link meshes and inertias: example-robot-data, attached through the URDF-to-DH transforms of optdesign.collision.urdf_links. Bracket and probe: cylinders; probe mass 0.2 kg (cardiac phased-array probes: 0.15-0.25 kg), bracket 0.942 kg/m (aluminium tube estimate). Velocity limits are placeholders (the study uses none). -->
  <link name="link_0">
    <inertial>
      <origin xyz="-0.041017999999999999 -0.00013999999999999999 0.049973999999999998" rpy="0 -0 0" />
      <mass value="0.629769" />
      <inertia ixx="0.00315" ixy="8.2904e-07" ixz="0.00015" iyy="0.00388" iyz="8.2299e-06" izz="0.004285" />
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 -0 0" />
      <geometry>
        <mesh filename="../../meshes/link0-dfc6d94330de.stl" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 -0 0" />
      <geometry>
        <mesh filename="../../meshes/link0-dfc6d94330de.stl" />
      </geometry>
    </collision>
  </link>
  <link name="link_1">
    <inertial>
      <origin xyz="0.003875 0.002081 0.28538000000000002" rpy="0 -0 0" />
      <mass value="4.970684" />
      <inertia ixx="0.70337" ixy="-0.000139" ixz="0.006772" iyy="0.70661" iyz="0.019169" izz="0.009117" />
    </inertial>
    <visual>
      <origin xyz="0 0 0.33300000000000002" rpy="0 -0 0" />
      <geometry>
        <mesh filename="../../meshes/link1-e41a39a94108.stl" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0.33300000000000002" rpy="0 -0 0" />
      <geometry>
        <mesh filename="../../meshes/link1-e41a39a94108.stl" />
      </geometry>
    </collision>
  </link>
  <link name="link_2">
    <inertial>
      <origin xyz="-0.0031410000000000001 -0.028719999999999999 0.0034949999999999951" rpy="1.6081226496766364e-16 -0 0" />
      <mass value="0.646926" />
      <inertia ixx="0.007962" ixy="-0.003925" ixz="0.010254" iyy="0.02811" iyz="0.000704" izz="0.025995" />
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.6081226496766364e-16 -0 0" />
      <geometry>
        <mesh filename="../../meshes/link2-370f7605a0fa.stl" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.6081226496766364e-16 -0 0" />
      <geometry>
        <mesh filename="../../meshes/link2-370f7605a0fa.stl" />
      </geometry>
    </collision>
  </link>
  <link name="link_3">
    <inertial>
      <origin xyz="0.027518000000000001 0.039251999999999933 0.249498" rpy="0 -0 0" />
      <mass value="3.228604" />
      <inertia ixx="0.037242" ixy="-0.004761" ixz="-0.011396" iyy="0.036155" iyz="-0.012805" izz="0.01083" />
    </inertial>
    <visual>
      <origin xyz="0 -7.0166095156309894e-17 0.316" rpy="0 -0 0" />
      <geometry>
        <mesh filename="../../meshes/link3-0a8d638b9349.stl" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="0 -7.0166095156309894e-17 0.316" rpy="0 -0 0" />
      <geometry>
        <mesh filename="../../meshes/link3-0a8d638b9349.stl" />
      </geometry>
    </collision>
  </link>
  <link name="link_4">
    <inertial>
      <origin xyz="-0.053170000000000002 0.104419 0.027454000000000051" rpy="-1.6081226496766364e-16 -0 0" />
      <mass value="3.587895" />
      <inertia ixx="0.025853" ixy="0.007796" ixz="-0.001332" iyy="0.019552" iyz="0.008641" izz="0.028323" />
    </inertial>
    <visual>
      <origin xyz="0 0 7.0166095156309906e-17" rpy="-1.6081226496766364e-16 -0 0" />
      <geometry>
        <mesh filename="../../meshes/link4-0180ebb5772e.stl" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="0 0 7.0166095156309906e-17" rpy="-1.6081226496766364e-16 -0 0" />
      <geometry>
        <mesh filename="../../meshes/link4-0180ebb5772e.stl" />
      </geometry>
    </collision>
  </link>
  <link name="link_5">
    <inertial>
      <origin xyz="-0.011953 0.041065000000000011 0.3455629999999999" rpy="0 -0 0" />
      <mass value="1.225946" />
      <inertia ixx="0.035549" ixy="-0.002117" ixz="-0.004037" iyy="0.029474" iyz="0.000229" izz="0.008627" />
    </inertial>
    <visual>
      <origin xyz="0 1.509903313490213e-17 0.3839999999999999" rpy="0 -0 0" />
      <geometry>
        <mesh filename="../../meshes/link5-dd17e688c787.stl" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="0 1.509903313490213e-17 0.3839999999999999" rpy="0 -0 0" />
      <geometry>
        <mesh filename="../../meshes/link5-dd17e688c787.stl" />
      </geometry>
    </collision>
  </link>
  <link name="link_6">
    <inertial>
      <origin xyz="0.060149000000000001 -0.014117000000000001 -0.010517000000000014" rpy="-1.6081226496766364e-16 -0 0" />
      <mass value="1.666555" />
      <inertia ixx="0.001964" ixy="0.000109" ixz="-0.001158" iyy="0.004354" iyz="0.000341" izz="0.005433" />
    </inertial>
    <visual>
      <origin xyz="0 0 -1.509903313490213e-17" rpy="-1.6081226496766364e-16 -0 0" />
      <geometry>
        <mesh filename="../../meshes/link6-20b768e99a0e.stl" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="0 0 -1.509903313490213e-17" rpy="-1.6081226496766364e-16 -0 0" />
      <geometry>
        <mesh filename="../../meshes/link6-20b768e99a0e.stl" />
      </geometry>
    </collision>
  </link>
  <link name="link_7">
    <inertial>
      <origin xyz="0.010517 -0.0042519999999999945 0.061596999999999999" rpy="-3.2162452993532727e-16 -0 0" />
      <mass value="0.735522" />
      <inertia ixx="0.012516" ixy="-0.000428" ixz="-0.001196" iyy="0.010027" iyz="-0.000741" izz="0.004815" />
    </inertial>
    <visual>
      <origin xyz="0 -1.5099033134902142e-17 0" rpy="-3.2162452993532727e-16 -0 0" />
      <geometry>
        <mesh filename="../../meshes/link7-92ac6afcf757.stl" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="0 -1.5099033134902142e-17 0" rpy="-3.2162452993532727e-16 -0 0" />
      <geometry>
        <mesh filename="../../meshes/link7-92ac6afcf757.stl" />
      </geometry>
    </collision>
  </link>
  <joint name="panda_joint1" type="revolute">
    <origin xyz="0 0 0" rpy="0 -0 0" />
    <parent link="link_0" />
    <child link="link_1" />
    <axis xyz="0 0 1" />
    <limit lower="-2.8972465583105871" upper="2.8972465583105871" effort="87" velocity="2" />
  </joint>
  <joint name="panda_joint2" type="revolute">
    <origin xyz="0 0 0.33300000000000002" rpy="-1.5707963267948966 -0 0" />
    <parent link="link_1" />
    <child link="link_2" />
    <axis xyz="0 0 1" />
    <limit lower="-1.7627825445142729" upper="1.7627825445142729" effort="87" velocity="2" />
  </joint>
  <joint name="panda_joint3" type="revolute">
    <origin xyz="0 0 0" rpy="1.5707963267948966 -0 0" />
    <parent link="link_2" />
    <child link="link_3" />
    <axis xyz="0 0 1" />
    <limit lower="-2.8972465583105871" upper="2.8972465583105871" effort="87" velocity="2" />
  </joint>
  <joint name="panda_joint4" type="revolute">
    <origin xyz="0.082500000000000004 0 0.316" rpy="1.5707963267948966 -0 0" />
    <parent link="link_3" />
    <child link="link_4" />
    <axis xyz="0 0 1" />
    <limit lower="-3.0717794835100198" upper="-0.069813170079773182" effort="87" velocity="2" />
  </joint>
  <joint name="panda_joint5" type="revolute">
    <origin xyz="-0.082500000000000004 0 0" rpy="-1.5707963267948966 -0 0" />
    <parent link="link_4" />
    <child link="link_5" />
    <axis xyz="0 0 1" />
    <limit lower="-2.8972465583105871" upper="2.8972465583105871" effort="12" velocity="2" />
  </joint>
  <joint name="panda_joint6" type="revolute">
    <origin xyz="0 0 0.38400000000000001" rpy="1.5707963267948966 -0 0" />
    <parent link="link_5" />
    <child link="link_6" />
    <axis xyz="0 0 1" />
    <limit lower="-0.017453292519943295" upper="3.7524578917878086" effort="12" velocity="2" />
  </joint>
  <joint name="panda_joint7" type="revolute">
    <origin xyz="0.087999999999999995 0 0" rpy="1.5707963267948966 -0 0" />
    <parent link="link_6" />
    <child link="link_7" />
    <axis xyz="0 0 1" />
    <limit lower="-2.8972465583105871" upper="2.8972465583105871" effort="12" velocity="2" />
  </joint>
  <link name="flange">
    <visual>
      <origin xyz="-0.020273565741835073 0.0043121658264625162 0.028183728866428819" rpy="0.61811103603982565 -0.15182455144630369 -1.5707963267948966" />
      <geometry>
        <cylinder radius="0.02" length="0.069969559518973476" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="-0.020273565741835073 0.0043121658264625162 0.028183728866428819" rpy="0.61811103603982565 -0.15182455144630369 -1.5707963267948966" />
      <geometry>
        <cylinder radius="0.02" length="0.069969559518973476" />
      </geometry>
    </collision>
    <inertial>
      <origin xyz="-0.020273565741835073 0.0043121658264625162 0.028183728866428819" rpy="0.61811103603982565 -0.15182455144630369 -1.5707963267948966" />
      <mass value="0.0658788" />
      <inertia ixx="3.3465e-05" iyy="3.3465e-05" izz="1.31758e-05" ixy="0" ixz="0" iyz="0" />
    </inertial>
  </link>
  <joint name="flange_joint" type="fixed">
    <origin xyz="0 0 0.107" rpy="0 -0 0" />
    <parent link="link_7" />
    <child link="flange" />
  </joint>
  <link name="G">
    <visual>
      <origin xyz="0 0 0.040000000000000001" rpy="0 -0 0" />
      <geometry>
        <cylinder radius="0.025" length="0.080000000000000002" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0.040000000000000001" rpy="0 -0 0" />
      <geometry>
        <cylinder radius="0.025" length="0.080000000000000002" />
      </geometry>
    </collision>
    <inertial>
      <origin xyz="0 0 0.040000000000000001" rpy="0 -0 0" />
      <mass value="0.2" />
      <inertia ixx="0.000137917" iyy="0.000137917" izz="6.25e-05" ixy="0" ixz="0" iyz="0" />
    </inertial>
  </link>
  <joint name="G_joint" type="fixed">
    <origin xyz="-0.040547131483670146 0.0086243316529250325 0.056367457732857638" rpy="0 -0 0" />
    <parent link="flange" />
    <child link="G" />
  </joint>
  <link name="probe_tip" />
  <joint name="probe_tip_joint" type="fixed">
    <origin xyz="0 0 0.080000000000000002" rpy="0 -0 0" />
    <parent link="G" />
    <child link="probe_tip" />
  </joint>
</robot>
