<?xml version="1.0"?>
<robot name="ur5_design">
  <!-- optdesign export of 'ur5' with design x_G=-0.14961, y_G=-0.0672111, z_G=0.0919777, beta=0.394638. Joints: the DH rows of robots/ur5.toml (the study's kinematics). Link meshes and inertias: example-robot-data, attached through the URDF-to-DH transforms of optdesign.collision.urdf_links. Bracket and probe: cylinders; probe mass 0.2 kg (cardiac phased-array probes: 0.15-0.25 kg), bracket 0.942 kg/m (aluminium tube estimate). Velocity limits are placeholders (the study uses none). -->
  <link name="link_0">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 -3.1415926535895866" />
      <mass value="4.0" />
      <inertia ixx="0.00443333156" ixy="0.0" ixz="0.0" iyy="0.00443333156" iyz="0.0" izz="0.0072" />
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 -3.1415926535895866" />
      <geometry>
        <mesh filename="../meshes/base.stl" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 -3.1415926535895866" />
      <geometry>
        <mesh filename="../meshes/base.stl" />
      </geometry>
    </collision>
  </link>
  <link name="link_1">
    <inertial>
      <origin xyz="0 0 0.089159000000000002" rpy="0 0 -3.1415926535895866" />
      <mass value="3.7" />
      <inertia ixx="0.010267495893" ixy="0.0" ixz="0.0" iyy="0.010267495893" iyz="0.0" izz="0.00666" />
    </inertial>
    <visual>
      <origin xyz="0 0 0.089159000000000002" rpy="0 0 -3.1415926535895866" />
      <geometry>
        <mesh filename="../meshes/shoulder.stl" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0.089159000000000002" rpy="0 0 -3.1415926535895866" />
      <geometry>
        <mesh filename="../meshes/shoulder.stl" />
      </geometry>
    </collision>
  </link>
  <link name="link_2">
    <inertial>
      <origin xyz="-0.27999999999997194 -0.00034099999862894915 0.1358500000000579" rpy="1.5707963267946896 0 -1.5707963267997933" />
      <mass value="8.393" />
      <inertia ixx="0.22689067591" ixy="0.0" ixz="0.0" iyy="0.22689067591" iyz="0.0" izz="0.0151074" />
    </inertial>
    <visual>
      <origin xyz="2.809691910092263e-14 -0.00034100000000000796 0.13585" rpy="1.5707963267946896 0 -1.5707963267997933" />
      <geometry>
        <mesh filename="../meshes/upperarm.stl" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="2.809691910092263e-14 -0.00034100000000000796 0.13585" rpy="1.5707963267946896 0 -1.5707963267997933" />
      <geometry>
        <mesh filename="../meshes/upperarm.stl" />
      </geometry>
    </collision>
  </link>
  <link name="link_3">
    <inertial>
      <origin xyz="-0.24999999999999667 -0.000340999996694763 0.016150000000139601" rpy="1.5707963267946896 0 -1.5707963267997933" />
      <mass value="2.275" />
      <inertia ixx="0.049443313556" ixy="0.0" ixz="0.0" iyy="0.049443313556" iyz="0.0" izz="0.004095" />
    </inertial>
    <visual>
      <origin xyz="3.3306690738754696e-15 -0.00034099999791892266 0.016150000000087896" rpy="1.5707963267946896 0 -1.5707963267997933" />
      <geometry>
        <mesh filename="../meshes/forearm.stl" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="3.3306690738754696e-15 -0.00034099999791892266 0.016150000000087896" rpy="1.5707963267946896 0 -1.5707963267997933" />
      <geometry>
        <mesh filename="../meshes/forearm.stl" />
      </geometry>
    </collision>
  </link>
  <link name="link_4">
    <inertial>
      <origin xyz="-4.9999999996774847e-05 -0.00034099999599822295 0.016150000000169022" rpy="1.5707963267948966 2.0650148258027912e-13 -9.7930552556135808e-12" />
      <mass value="1.219" />
      <inertia ixx="0.111172755531" ixy="0.0" ixz="0.0" iyy="0.111172755531" iyz="0.0" izz="0.21942" />
    </inertial>
    <visual>
      <origin xyz="-4.9999999996774847e-05 -0.00034099999599822295 0.016150000000169022" rpy="1.5707963267948966 2.0650148258027912e-13 -9.7930552556135808e-12" />
      <geometry>
        <mesh filename="../meshes/wrist1.stl" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="-4.9999999996774847e-05 -0.00034099999599822295 0.016150000000169022" rpy="1.5707963267948966 2.0650148258027912e-13 -9.7930552556135808e-12" />
      <geometry>
        <mesh filename="../meshes/wrist1.stl" />
      </geometry>
    </collision>
  </link>
  <link name="link_5">
    <inertial>
      <origin xyz="-4.9999999977567988e-05 5.0000000169025949e-05 0.00034099999599822295" rpy="0 -9.7930552556135808e-12 -2.0694557179012918e-13" />
      <mass value="1.219" />
      <inertia ixx="0.111172755531" ixy="0.0" ixz="0.0" iyy="0.111172755531" iyz="0.0" izz="0.21942" />
    </inertial>
    <visual>
      <origin xyz="-4.9999999977567988e-05 5.0000000169025949e-05 0.00034099999599822295" rpy="0 -9.7930552556135808e-12 -2.0694557179012918e-13" />
      <geometry>
        <mesh filename="../meshes/wrist2.stl" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="-4.9999999977567988e-05 5.0000000169025949e-05 0.00034099999599822295" rpy="0 -9.7930552556135808e-12 -2.0694557179012918e-13" />
      <geometry>
        <mesh filename="../meshes/wrist2.stl" />
      </geometry>
    </collision>
  </link>
  <link name="link_6">
    <inertial>
      <origin xyz="-5.0000000904493191e-05 -0.00039099999599821744 5.0000000169012071e-05" rpy="1.5707963267948966 2.0650148258027912e-13 -9.7930552556135808e-12" />
      <mass value="0.1879" />
      <inertia ixx="0.0171364731454" ixy="0.0" ixz="0.0" iyy="0.0171364731454" iyz="0.0" izz="0.033822" />
    </inertial>
    <visual>
      <origin xyz="-5.0000000904493191e-05 -0.00039099999599821744 5.0000000169012071e-05" rpy="1.5707963267948966 2.0650148258027912e-13 -9.7930552556135808e-12" />
      <geometry>
        <mesh filename="../meshes/wrist3.stl" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="-5.0000000904493191e-05 -0.00039099999599821744 5.0000000169012071e-05" rpy="1.5707963267948966 2.0650148258027912e-13 -9.7930552556135808e-12" />
      <geometry>
        <mesh filename="../meshes/wrist3.stl" />
      </geometry>
    </collision>
  </link>
  <joint name="shoulder_pan" type="revolute">
    <origin xyz="0 0 0" rpy="0 -0 0" />
    <parent link="link_0" />
    <child link="link_1" />
    <axis xyz="0 0 1" />
    <limit lower="-6.2831853071795862" upper="6.2831853071795862" effort="150" velocity="2" />
  </joint>
  <joint name="shoulder_lift" type="revolute">
    <origin xyz="0 0 0.089499999999999996" rpy="1.5707963267948966 -0 0" />
    <parent link="link_1" />
    <child link="link_2" />
    <axis xyz="0 0 1" />
    <limit lower="-6.2831853071795862" upper="6.2831853071795862" effort="150" velocity="2" />
  </joint>
  <joint name="elbow" type="revolute">
    <origin xyz="-0.42499999999999999 0 0" rpy="0 -0 0" />
    <parent link="link_2" />
    <child link="link_3" />
    <axis xyz="0 0 1" />
    <limit lower="-6.2831853071795862" upper="6.2831853071795862" effort="150" velocity="2" />
  </joint>
  <joint name="wrist_1" type="revolute">
    <origin xyz="-0.39219999999999999 0 0" rpy="0 -0 0" />
    <parent link="link_3" />
    <child link="link_4" />
    <axis xyz="0 0 1" />
    <limit lower="-6.2831853071795862" upper="6.2831853071795862" effort="28" velocity="2" />
  </joint>
  <joint name="wrist_2" type="revolute">
    <origin xyz="0 0 0.1091" rpy="1.5707963267948966 -0 0" />
    <parent link="link_4" />
    <child link="link_5" />
    <axis xyz="0 0 1" />
    <limit lower="-6.2831853071795862" upper="6.2831853071795862" effort="28" velocity="2" />
  </joint>
  <joint name="wrist_3" type="revolute">
    <origin xyz="0 0 0.094600000000000004" rpy="-1.5707963267948966 -0 0" />
    <parent link="link_5" />
    <child link="link_6" />
    <axis xyz="0 0 1" />
    <limit lower="-6.2831853071795862" upper="6.2831853071795862" effort="28" velocity="2" />
  </joint>
  <link name="flange">
    <visual>
      <origin xyz="-0.07480482651966204 -0.033605553773329605 0.045988862900967736" rpy="0.92001841300285614 0.63105540064925503 -1.5707963267948966" />
      <geometry>
        <cylinder radius="0.02" length="0.18804330167249125" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="-0.07480482651966204 -0.033605553773329605 0.045988862900967736" rpy="0.92001841300285614 0.63105540064925503 -1.5707963267948966" />
      <geometry>
        <cylinder radius="0.02" length="0.18804330167249125" />
      </geometry>
    </collision>
    <inertial>
      <origin xyz="-0.07480482651966204 -0.033605553773329605 0.045988862900967736" rpy="0.92001841300285614 0.63105540064925503 -1.5707963267948966" />
      <mass value="0.177049" />
      <inertia ixx="0.000539415" iyy="0.000539415" izz="3.54099e-05" ixy="0" ixz="0" iyz="0" />
    </inertial>
  </link>
  <joint name="flange_joint" type="fixed">
    <origin xyz="0 0 0.082299999999999998" rpy="0 -0 0" />
    <parent link="link_6" />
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
    <origin xyz="-0.14960965303932408 -0.06721110754665921 0.091977725801935473" rpy="0.39463760054215857 -0 0" />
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
